"""Held-out validation in calibrate on the real UR10e logs (by log, by day, by motion type),
the margin it chooses, and the warning for logs beyond the calibrated state region.

The reference is the data set's description: the push log holds four hand pushes
(test_ur10e.py), the other logs none."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sensorless.offline.calibration import (
    CalibrationSettings,
    calibrate,
    coverage,
    coverage_warning,
)
from sensorless.offline.robot import load_robot
from sensorless.offline.signals import signals
from sensorless.offline.validation import cross_validate, folds, read_meta

EX = Path(__file__).resolve().parents[2] / "examples" / "ur10e"
DATA = EX / "data"
FREE = [f"static_pose_p{i}.csv" for i in range(1, 6)] + [
    "moving_20_02_05-20sec_12harm.csv",
    "moving_20_02_06-20sec_10harm.csv",
    "moving_20_02_12-50sec_12harm.csv",
]


@pytest.fixture(scope="module")
def logs():
    cfg = load_robot(EX / "robot.toml")
    model = cfg.build_model()
    runs = [signals(cfg, model, DATA / f) for f in FREE]
    push = signals(cfg, model, DATA / "collision_push_pose_1.csv")
    return cfg, model, runs, push


def test_the_meta_file_gives_four_days_and_two_free_motion_types(logs) -> None:
    _, _, runs, _ = logs
    meta = read_meta(EX / "logs.csv")
    assert len(folds(runs, "day", meta)) == 4 and len(folds(runs, "motion", meta)) == 2
    assert len(folds(runs, "file", None)) == 8


@pytest.mark.parametrize("kind", ["file", "day"])
def test_state_dependent_beats_constant_at_zero_held_out_false_alarm(logs, kind: str) -> None:
    cfg, model, runs, push = logs
    res = cross_validate(cfg, model, runs, [push], kind, read_meta(EX / "logs.csv"))
    at = res["at_zero_held_out_false_alarm"]
    state, const = at["state"], at["constant"]
    assert state["margin"] is not None and const["margin"] is not None
    assert state["margin"] <= const["margin"]  # less margin needed for no held-out alarm
    assert state["events"] == 4  # every push of the held-out push log
    assert const["events"] < state["events"]  # the constant, just as clean, misses some
    # the held-out false-alarm time falls with the margin, for both models
    for name in ("state", "constant"):
        fa = list(res["held_out_false_alarm_s"][name].values())
        assert fa == sorted(fa, reverse=True)


def test_leaving_out_a_motion_type_shows_what_static_logs_cannot_teach(logs) -> None:
    # trained on the static poses only, no model learns the moving residual: with the
    # speed terms at zero the state-dependent level is its stiction band, closed in motion
    cfg, model, runs, push = logs
    res = cross_validate(cfg, model, runs, [push], "motion", read_meta(EX / "logs.csv"))
    static_fold = next(f for f in res["per_fold"] if f["fold"] == "fourier")
    assert all(row["false_alarm_s_state"] > 10.0 for row in static_fold["margins"])
    assert res["at_zero_held_out_false_alarm"]["state"]["margin"] is None


def test_a_log_beyond_the_calibrated_region_is_flagged(logs) -> None:
    cfg, model, runs, _ = logs
    static = runs[:2]
    th = calibrate(cfg, model, static, CalibrationSettings())
    assert th.n == 6
    cov = coverage(static)
    w = coverage_warning(runs[5], cov)  # a fast Fourier trajectory
    assert w is not None and w["code"] == "leaves_calibrated_region"
    assert "‖q̇‖ up to 2.15" in w["message"]
    assert coverage_warning(runs[0], cov) is None  # a calibration log lies inside
    # the region is the largest of each feature over the calibration logs, by hand
    assert cov["qd_norm_max"] == [max(float(np.linalg.norm(s.qd, axis=1).max()) for s in static)]
    np.testing.assert_array_equal(
        cov["load_max"], np.max([np.abs(s.load).max(axis=0) for s in static], axis=0)
    )


def test_each_joint_keeps_a_model_that_never_asks_more_than_the_constant(logs) -> None:
    cfg, model, runs, push = logs
    res = cross_validate(cfg, model, runs, [push], "file")
    th = res["thresholds"]
    assert len(res["per_joint"]) == 6 and th.models == tuple(j["model"] for j in res["per_joint"])
    for j in res["per_joint"]:
        c = j["candidates"]
        assert set(c) == {"state", "state_no_load", "constant"}
        kept = c[j["model"]]
        assert kept["margin"] == j["margin"] and kept["false_alarm_s"] == 0.0
        assert c["constant"]["margin"] is not None  # the constant is clean at some margin
        assert kept["mean_level_nm"] <= c["constant"]["mean_level_nm"]
    # where the state model is kept, its moving-log level is below the constant's at rest-free
    # motion; the composed levels are, joint by joint, the kept candidate's own
    moving = runs[5]
    level = moving.levels(th)
    from sensorless.offline.calibration import CalibrationSettings, candidates

    fits = candidates(cfg, model, runs, CalibrationSettings())
    for i, j in enumerate(res["per_joint"]):
        own = moving.levels(fits[j["model"]].with_margin(j["margin"]))
        np.testing.assert_allclose(level[:, i], own[:, i], rtol=1e-12)
    # on the held-out push log the composed thresholds find the four pushes
    assert res["at_zero_held_out_false_alarm"]["per_joint"]["events"] == 4


def test_one_log_is_cut_into_blocks_of_time(logs) -> None:
    cfg, model, runs, _ = logs
    res = cross_validate(cfg, model, [runs[7]], [], "file")  # the 50-s Fourier log
    assert res["folds_by"] == "4 blocks of time" and res["folds"] == 4
    held = [f["held_out"] for f in res["per_fold"]]
    assert held == [[f"moving_20_02_12-50sec_12harm.csv [block {k}]"] for k in range(1, 5)]
    assert all(j["candidates"][j["model"]]["false_alarm_s"] == 0.0 for j in res["per_joint"])


def test_the_thresholds_file_records_each_joints_model_and_its_held_out_figures(
    logs, tmp_path: Path
) -> None:
    from sensorless.config import read_toml
    from sensorless.offline.thresholds_file import load_thresholds, write_thresholds

    cfg, model, runs, _ = logs
    res = cross_validate(cfg, model, runs, [], "file")
    path = tmp_path / "th.toml"
    write_thresholds(res["thresholds"], cfg, path, "test", runs, per_joint=res["per_joint"])
    assert load_thresholds(path, cfg) == res["thresholds"]  # models and margins exactly
    sel = read_toml(path)["selection"]
    for j in res["per_joint"]:
        i = j["joint"] - 1
        for cand, fig in j["candidates"].items():
            assert sel[f"{cand}_false_alarm_s"][i] == fig["false_alarm_s"]
            assert sel[f"{cand}_mean_level_nm"][i] == fig["mean_level_nm"]


SHARED = Path(__file__).resolve().parents[3] / "shared" / "data" / "ur10e"


@pytest.mark.skipif(not SHARED.is_dir(), reason="needs ../shared/data/ur10e")
def test_a_reversal_under_a_load_the_calibration_never_reversed_under_is_flagged(logs) -> None:
    from sensorless.offline.calibration import reversals

    cfg, model, runs, _ = logs
    sweep = signals(cfg, model, SHARED / "jointwise_joint_3.csv")  # the elbow, under gravity
    # its reversals, counted by hand: 12 turns of joint 3 over the 3.1-rad sweep, none elsewhere
    assert [len(r) for r in reversals(sweep.qd)] == [0, 0, 12, 0, 0, 0]
    calib = [*runs[:5], signals(cfg, model, SHARED / "jointwise_joint_4.csv")]
    cov = coverage(calib)  # static poses and a wrist sweep: joint 3 never reverses
    assert cov["reversal_load_max"][2] == 0.0
    w = coverage_warning(sweep, cov)
    assert w is not None and "joint 3 reverses 12 time(s) under |g| up to" in w["message"]
    # the Fourier logs reverse the elbow under more load than the sweep: no reversal warning
    cov = coverage([*runs, signals(cfg, model, SHARED / "jointwise_joint_4.csv")])
    turns = reversals(sweep.qd)[2]
    assert cov["reversal_load_max"][2] > np.abs(sweep.load[turns, 2]).max()
    w = coverage_warning(sweep, cov)
    assert w is None or "reverses" not in w["message"]


def test_a_thresholds_file_from_before_per_joint_models_still_reads(logs, tmp_path: Path) -> None:
    from sensorless.offline.thresholds_file import load_thresholds, write_thresholds

    cfg, model, runs, _ = logs
    th = calibrate(cfg, model, runs, CalibrationSettings())
    path = tmp_path / "th.toml"
    write_thresholds(th, cfg, path, "test", runs)
    old = [ln for ln in path.read_text().splitlines()
           if not ln.startswith(("models =", "margins =", "e =", "qd_abs_max =",
                                 "reversal_load_max ="))]  # fmt: skip
    path.write_text("\n".join(old) + "\n")
    assert load_thresholds(path, cfg) == th  # what the new keys default to is the old levels
