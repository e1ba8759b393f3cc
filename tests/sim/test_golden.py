"""The one runner reproduces the outputs of the two parallel paths it replaced (frozen in
``tests/golden/`` before the redesign; see its README), bit for bit where the arithmetic is
unchanged, and names every quantity whose meaning was unified on purpose."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest

from sensorless.core import native
from sensorless.report.summary import summarize
from sensorless.sim.runner import build_model, run
from sensorless.sim.scenario import load_scenario

# its module fixtures are expensive runs: one worker runs the whole module (make test: xdist)
pytestmark = pytest.mark.xdist_group("golden")

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = ROOT / "tests" / "golden"
CASES = {
    "paper_2r_seed0": (ROOT / "scenarios" / "paper_2r.toml", 10),
    "panda_link7": (ROOT / "tests" / "golden" / "panda_link7.toml", 5),  # the input frozen
}
# The paper scenario's own choices changed on purpose after the freeze (gains by a stated
# criterion, scenarios/paper_2r_gains.py; s_d on the run's clock); the frozen run is the
# runner's safety net, so it is held with the choices it was frozen with, set here.
FROZEN_CHOICES = {
    "paper_2r_seed0": {
        "free_motion": {"Kp": (9.0, 64.0), "Kd": (6.0, 5.0)},
        "hybrid": {"s_clock": "switch"},
    },
}
# The frozen runs used the Python observer. The native one (sensorless._native) takes
# exp(−K Δt) from the C library, numpy's vectorized exp differs from it by 1 ulp for ~5 % of
# arguments: the 2R run is then equal to 1e-9 (as MuJoCo's below). The Python one was bit for
# bit on the CPU that froze it (another CPU: FLIP_COUNTS).
# (Panda: held to 1e-9 either way, MuJoCo's last bits; one run suffices.)
RUNS = [("paper_2r_seed0", "native"), ("paper_2r_seed0", "python"), ("panda_link7", "native")]
# f = ‖r‖: the 2R path used math.hypot, the arm path and now both np.linalg.norm (last bit)
LAST_BIT = {"f"}
# the RK4 plant logged τ_c at t_k; it now logs its mean over [t_{k−1}, t_k], as MuJoCo does
# (what eq. 7 of the residual sees). The golden file holds the old value at k and k − 1.
MEAN_OVER_STEP = {"tau_c_1", "tau_c_2"}
# renamed summary keys (one name per quantity) and what replaced them
RENAMED = {
    "max_abs_tau": "max_abs_tau_nm",
    "max_abs_residual_free_nm": "residual_free_max_nm",
    "false_alarm": "false_alarms",
}


# Last bits are the CPU's: numpy's SIMD sin/cos/exp and the C library's exp pick their code by
# CPU feature (AVX2, AVX-512, FMA), and the frozen files came from one CPU. On another, the
# arithmetic agrees to the last bits through free motion, detection and the switch; the
# hybrid loop then amplifies them (1e-17 rad at the switch, 1e-5 rad four seconds later,
# measured on an AMD EPYC) until a quantized position lands on the other side of an encoder
# count edge: from there on it is another, equally valid, quantized run. So, where a count
# flips — and, on the Python path, only if some signal already differs in its last bits
# before the switch (on the CPU that froze the files it is bit for bit, flip or not) — the
# flip must come after the switch, every signal is held to 1e-9 up to the switch, q within
# FLIP_COUNTS counts after it, and the statistics of the hybrid window to FLIP_REL.
FLIP_COUNTS = 4
FLIP_REL = 0.03
HYBRID_STATS = {
    "f_mean",
    "f_peak_to_peak",
    "s_rms_error",
    "normal_force_mean",
    "normal_force_peak_to_peak",
    "normal_force_peak_to_peak_rel",
    "contact_angle_excursion_deg",
    "max_abs_tau",
}  # fmt: skip  (the identification keys are of the window before the switch: held as before)
SKIP = {"tau_c_prev_1", "tau_c_prev_2"}


def count_flip(name: str, cols: dict[str, np.ndarray]) -> int | None:
    """First decimated sample whose encoder reading differs from the frozen run's by a count
    (None: none does; the MuJoCo Panda has exact sensing)."""
    path, every = CASES[name]
    counts = load_scenario(path).sensors.counts_per_turn
    if not counts:
        return None
    golden = np.load(GOLDEN / f"{name}_log.npz")
    res = 2 * np.pi / np.array(counts)
    diff = np.column_stack(
        [np.abs(cols[f"q_meas_{i + 1}"][::every] - golden[f"q_meas_{i + 1}"]) / res[i]
         for i in range(len(counts))]
    )  # fmt: skip
    flipped = np.flatnonzero(np.any(diff > 0.5, axis=1))
    return int(flipped[0]) if flipped.size else None


def another_cpu(label: str, cols: dict[str, np.ndarray], flip: int | None) -> bool:
    """Whether the run is another CPU's (module comment above FLIP_COUNTS); ``flip``: its
    :func:`count_flip`."""
    name = label.removesuffix(" (native)")
    if flip is None:
        return False
    if label.endswith("(native)"):
        return True  # the native exp differs in its last bits on every CPU
    frozen = np.load(GOLDEN / f"{name}_log.npz")
    summary = json.loads((GOLDEN / f"{name}_summary.json").read_text())
    k = int(np.searchsorted(frozen["t"], summary["switch_s"]))
    every = CASES[name][1]
    keys = set(frozen.files) - SKIP - MEAN_OVER_STEP - LAST_BIT
    return any(not np.array_equal(cols[key][::every][:k], frozen[key][:k]) for key in keys)


class Case(NamedTuple):
    """One reproduced run: label, summary, log columns, its count flip, another CPU's."""

    label: str
    summary: dict
    cols: dict[str, np.ndarray]
    flip: int | None
    relaxed: bool


@pytest.fixture(scope="module", params=RUNS, ids=["-".join(run) for run in RUNS])
def case(request) -> Case:
    name, mode = request.param
    path, _ = CASES[name]
    sc = load_scenario(path)
    for table, values in FROZEN_CHOICES.get(name, {}).items():
        sc = dataclasses.replace(sc, **{table: dataclasses.replace(getattr(sc, table), **values)})
    with pytest.MonkeyPatch.context() as mp:
        if mode == "python":
            mp.setenv("SENSORLESS_NATIVE", "0")
        elif native.unavailable_reason():
            pytest.skip(native.unavailable_reason())
        res = run(sc)
        summary = summarize(sc, res, build_model(sc))
    exact = mode == "python" or not native.module()
    label, cols = (name if exact else f"{name} (native)"), res.log.columns()
    flip = count_flip(name, cols)
    return Case(label, summary, cols, flip, another_cpu(label, cols, flip))


def test_log_reproduced(case: Case) -> None:
    label, cols, relaxed = case.label, case.cols, case.relaxed
    name = label.removesuffix(" (native)")
    every = CASES[name][1]
    frozen = np.load(GOLDEN / f"{name}_log.npz")
    upto = slice(None)
    if relaxed:  # another CPU's last bits (see FLIP_COUNTS): held to the switch, then q
        assert case.flip is not None
        summary = json.loads((GOLDEN / f"{name}_summary.json").read_text())
        assert frozen["t"][case.flip] > summary["switch_s"], frozen["t"][case.flip]
        k_sw = int(np.searchsorted(frozen["t"], summary["switch_s"]))
        path, _ = CASES[name]
        res = 2 * np.pi / np.array(load_scenario(path).sensors.counts_per_turn)
        for i, count in enumerate(res):
            q = cols[f"q_{i + 1}"][::every][k_sw:]
            assert np.abs(q - frozen[f"q_{i + 1}"][k_sw:]).max() <= FLIP_COUNTS * count
        upto = slice(None, k_sw)
    golden = {k: frozen[k][upto] for k in frozen.files}
    for key in golden:
        if key.startswith("tau_c_prev_"):
            continue
        new = cols[key][::every][upto]
        if key in MEAN_OVER_STEP and name == "paper_2r_seed0":
            # the mean over 1 ms differs from the end value by at most the change over the
            # step, |τ_c(t_k) − τ_c(t_{k−1})| where τ_c is monotonic, plus the curvature term
            # T_s² max|τ̈_c| / 8 at turning points (a one-count dither moves the contact
            # point: below 2e-6 N·m in this run, against 0.12 N·m of contact torque)
            old, prev = golden[key], golden[key.replace("tau_c_", "tau_c_prev_")]
            assert np.all(np.abs(new - old) <= np.abs(old - prev) + 2e-6), key
            moved = np.abs(new - old).max()
            assert 0 < moved < 0.05 * np.abs(old).max(), key  # it did change, and little
        elif key in LAST_BIT:
            np.testing.assert_allclose(new, golden[key], rtol=1e-14, atol=1e-16, err_msg=key)
        elif name == "panda_link7" or label.endswith("(native)") or relaxed:
            # MuJoCo's own arithmetic changes in its last bits between releases (4.0.1 froze
            # this file; on the locked 4.2.0 q̇ first differs at 1.12 s, just after the
            # contact at 1.106 s; the native exp moves r from 5 ms), and numpy's and the C
            # library's between CPUs (FLIP_COUNTS): equal to 1e-9, not bit for bit (measured
            # on uv.lock's versions: the largest deviation is 9 % of this tolerance)
            np.testing.assert_allclose(new, golden[key], rtol=1e-9, atol=1e-12, err_msg=key)
        else:  # the RK4 plant is numpy alone: bit for bit on the CPU that froze it
            np.testing.assert_array_equal(new, golden[key], err_msg=key)


def test_summary_reproduced(case: Case) -> None:
    label, summary, relaxed = case.label, case.summary, case.relaxed
    name = label.removesuffix(" (native)")
    golden = json.loads((GOLDEN / f"{name}_summary.json").read_text())
    for key, old in golden.items():
        new = summary.get(RENAMED.get(key, key))
        if relaxed and key in HYBRID_STATS:  # another CPU's quantized hybrid run
            if key == "f_peak_to_peak":
                new = summary["f_peak_to_peak_rel"] * 0.1
            elif key == "normal_force_peak_to_peak":
                new = summary["normal_force_peak_to_peak_rel"] * summary["normal_force_mean"]
            np.testing.assert_allclose(new, old, rtol=FLIP_REL, err_msg=key)
            continue
        if key == "false_alarm":  # a bool became a count of episodes
            assert new == int(old), key
        elif key == "max_abs_residual_free_nm" or (
            key == "residual_free_max_nm" and not isinstance(old, list)
        ):
            np.testing.assert_allclose(np.max(new), np.max(old), atol=1e-6, err_msg=key)  # 6 digits
        elif key == "f_peak_to_peak":  # now relative to f_d
            assert summary["f_peak_to_peak_rel"] == pytest.approx(old / 0.1, rel=1e-5)
        elif key == "normal_force_peak_to_peak":  # now relative to the mean
            rel = summary["normal_force_peak_to_peak_rel"]
            assert rel == pytest.approx(old / golden["normal_force_mean"], rel=1e-5)
        elif key == "isolation_note" and old is not None:
            assert ("moment arm 15.0 mm" in old) == ("moment arm 15.0 mm" in new)
        elif isinstance(old, float):
            assert new == pytest.approx(old, rel=1e-5, abs=1e-9), key
        elif isinstance(old, list):
            np.testing.assert_allclose(new, old, rtol=1e-6, err_msg=key)
        else:
            assert new == old, key
