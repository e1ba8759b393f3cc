"""The native core's figures, each next to its baseline measured in the same run; writes
``out/bench.json`` (one number per key) and prints the table.

* per-sample observer update, 7 joints (Panda) and the 2R: the Python API on the native core,
  the Python reference (``SENSORLESS_NATIVE=0``), the raw Pinocchio calls from Python;
* the same in C++ (``native/bench``, built here with CMake against the installed package):
  the O(n) terms pass and the observer update against Pinocchio's crba + Coriolis matrix +
  gravity;
* the batch residual and offline analysis over the UR10e's 6-joint log;
* real-time factors of the paper's 2R run and of the MuJoCo Panda closed loop at a 0.5 ms
  step, and MuJoCo stepping the same model alone.

Run: ``make bench``. Not a test: nothing here fails on a time.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pinocchio as pin

from sensorless.core import native
from sensorless.core.batch import residual_batch
from sensorless.core.observer import MomentumObserver
from sensorless.core.pinocchio_model import PinocchioModel
from sensorless.core.planar2r import Planar2R
from sensorless.files import write_file_atomic
from sensorless.offline.analysis import find_events
from sensorless.offline.calibration import CalibrationSettings, calibrate
from sensorless.offline.robot import load_robot
from sensorless.offline.signals import signals
from sensorless.robots import example_robot_data_urdf

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "out" / "bench.json"
FINGERS = {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}


@contextlib.contextmanager
def python_reference() -> Iterator[None]:
    """The pure Python path (the native core switched off) inside the block."""
    old = os.environ.get("SENSORLESS_NATIVE")
    os.environ["SENSORLESS_NATIVE"] = "0"
    try:
        yield
    finally:
        if old is None:
            del os.environ["SENSORLESS_NATIVE"]
        else:
            os.environ["SENSORLESS_NATIVE"] = old


def per_call_us(fn: Callable[[], object], n: int = 20000, rounds: int = 5) -> float:
    """Best of ``rounds`` means over ``n`` calls [µs] (the least disturbed by the machine)."""
    for _ in range(min(n, 500)):
        fn()
    best = np.inf
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n * 1e6)
    return float(best)


def observer_update_us(model: object, n: int) -> float:
    rng = np.random.default_rng(0)
    q, qd, tau = rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)
    obs = MomentumObserver(model, 50.0)  # type: ignore[arg-type]
    obs.reset(0.0, q, qd)
    clock = [0.0]

    def update() -> None:
        clock[0] += 1e-3
        obs.update(clock[0], q, qd, tau)

    return per_call_us(update)


def raw_pinocchio_us(arm: PinocchioModel) -> float:
    """crba + Coriolis matrix + gravity from Python (what an observer on the matrices calls)."""
    rng = np.random.default_rng(0)
    q, qd = rng.uniform(-1, 1, arm.n), rng.uniform(-1, 1, arm.n)
    m, d = arm.model, arm.data

    def raw() -> None:
        pin.crba(m, d, q)
        pin.computeCoriolisMatrix(m, d, q, qd)
        pin.computeGeneralizedGravity(m, d, q)

    return per_call_us(raw)


def cpp_figures(arm: PinocchioModel) -> dict[str, float]:
    """Build native/bench against the installed package and run it on ``arm``."""
    cmake = shutil.which("cmake")
    if cmake is None or native.module() is None:
        return {}
    cmeel = subprocess.run(
        [sys.executable, "-m", "cmeel", "cmake"], check=True, capture_output=True, text=True
    ).stdout.strip()
    with tempfile.TemporaryDirectory() as tmp:
        build = Path(tmp) / "build"
        t0 = time.perf_counter()
        subprocess.run(
            [cmake, "-S", str(ROOT / "native" / "bench"), "-B", str(build),
             f"-Dsensorless_DIR={native.cmake_dir()}", f"-DCMEEL_PREFIX={cmeel}"],
            check=True, capture_output=True, text=True,
        )  # fmt: skip
        subprocess.run([cmake, "--build", str(build)], check=True, capture_output=True)
        compile_s = time.perf_counter() - t0
        model_file = Path(tmp) / "model.txt"
        model_file.write_text(arm.model.saveToString())
        out = subprocess.run(
            [str(build / "bench_terms"), str(model_file)], check=True, capture_output=True,
            text=True,
        ).stdout  # fmt: skip
    figures = json.loads(out)
    return {
        "observer_update_us_7dof_cpp": figures["update_us"],
        "terms_pass_us_7dof_cpp": figures["terms_us"],
        "raw_pinocchio_calls_us_7dof_cpp": figures["pinocchio_crba_coriolis_gravity_us"],
        "raw_pinocchio_rnea_calls_us_7dof_cpp": figures["pinocchio_rnea_coriolis_gravity_us"],
        "cpp_bench_compile_s": compile_s,
    }


def ur10e_figures() -> dict[str, float]:
    cfg = load_robot(ROOT / "examples" / "ur10e" / "robot.toml")
    model = cfg.build_model()
    log = ROOT / "examples" / "ur10e" / "data" / "moving_20_02_12-50sec_12harm.csv"
    run = signals(cfg, model, log)
    tiles = 10  # the 50 s log ten times: 500 s at 500 Hz
    t = np.concatenate([run.t + k * (run.t[-1] + 0.002) for k in range(tiles)])
    q, qd, tau = (np.tile(a, (tiles, 1)) for a in (run.log.q, run.qd, run.tau))

    def batch_rate() -> float:
        t0 = time.perf_counter()
        residual_batch(model, cfg.observer.K, t, q, qd, tau)
        return len(t) / (time.perf_counter() - t0)

    def analyze_rate() -> float:  # what `sensorless analyze` does: CSV → signals → events
        th = calibrate(cfg, model, [run], CalibrationSettings())
        t0 = time.perf_counter()
        full = signals(cfg, model, log)
        find_events(full, th.levels(full.qd, full.qdd, full.load), th.collision_factor)
        return len(full.t) / (time.perf_counter() - t0)

    batch = max(batch_rate() for _ in range(3))
    analyze = max(analyze_rate() for _ in range(3))
    with python_reference():
        batch_ref = max(batch_rate() for _ in range(2))
        analyze_ref = max(analyze_rate() for _ in range(2))
    return {
        "batch_residual_samples_per_s_6dof": batch,
        "batch_residual_samples_per_s_6dof_python_reference": batch_ref,
        "analyze_samples_per_s_6dof": analyze,
        "analyze_samples_per_s_6dof_python_reference": analyze_ref,
    }


def real_time_factors() -> dict[str, float]:
    import mujoco

    from sensorless.sim.mujoco_plant import MujocoPlant
    from sensorless.sim.runner import build_plant, run
    from sensorless.sim.scenario import load_scenario

    paper = load_scenario(ROOT / "scenarios" / "paper_2r.toml")
    res = run(paper)
    paper_rtf = paper.simulation.duration / res.wall_time
    with python_reference():
        res = run(paper)
    paper_rtf_ref = paper.simulation.duration / res.wall_time

    base = load_scenario(ROOT / "scenarios" / "panda" / "panda_link7.toml")
    sc = dataclasses.replace(base, plant=dataclasses.replace(base.plant, step=5e-4))
    res = run(sc)
    duration = float(res.log.t[-1])
    panda_rtf = duration / res.wall_time
    with python_reference():
        res = run(sc)
    panda_rtf_ref = float(res.log.t[-1]) / res.wall_time
    plant = build_plant(sc)
    assert isinstance(plant, MujocoPlant)
    steps = round(duration / 5e-4)
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(plant.model, plant.data)
    mujoco_rtf = duration / (time.perf_counter() - t0)
    return {
        "paper_2r_real_time_factor": paper_rtf,
        "paper_2r_real_time_factor_python_reference": paper_rtf_ref,
        "mujoco_panda_real_time_factor": panda_rtf,
        "mujoco_panda_real_time_factor_python_reference": panda_rtf_ref,
        "mujoco_alone_real_time_factor": mujoco_rtf,
    }


def main() -> None:
    if native.module() is None:
        print(f"native core not available: {native.unavailable_reason()}", file=sys.stderr)
    panda = PinocchioModel(example_robot_data_urdf("panda_description/urdf/panda.urdf"), FINGERS)
    two = Planar2R()
    results: dict[str, float] = {
        "observer_update_us_7dof": observer_update_us(panda, 7),
        "raw_pinocchio_calls_us_7dof_python": raw_pinocchio_us(panda),
        "observer_update_us_2r": observer_update_us(two, 2),
    }
    with python_reference():
        results["observer_update_us_7dof_python_reference"] = observer_update_us(panda, 7)
        results["observer_update_us_2r_python_reference"] = observer_update_us(two, 2)
    results |= cpp_figures(panda)
    results |= ur10e_figures()
    results |= real_time_factors()
    r = results
    ratios = {
        "ratio_update_7dof_python_reference_over_native": r[
            "observer_update_us_7dof_python_reference"
        ]
        / r["observer_update_us_7dof"],
        "ratio_update_7dof_over_raw_pinocchio_python": r["observer_update_us_7dof"]
        / r["raw_pinocchio_calls_us_7dof_python"],
        "ratio_batch_native_over_python_reference": r["batch_residual_samples_per_s_6dof"]
        / r["batch_residual_samples_per_s_6dof_python_reference"],
        "ratio_mujoco_panda_loop_over_mujoco_alone": r["mujoco_panda_real_time_factor"]
        / r["mujoco_alone_real_time_factor"],
    }
    if "observer_update_us_7dof_cpp" in r:
        ratios["ratio_update_7dof_python_over_raw_pinocchio_cpp"] = (
            r["observer_update_us_7dof"] / r["raw_pinocchio_calls_us_7dof_cpp"]
        )
        ratios["ratio_update_7dof_cpp_over_raw_pinocchio_cpp"] = (
            r["observer_update_us_7dof_cpp"] / r["raw_pinocchio_calls_us_7dof_cpp"]
        )
    results |= ratios
    results = {k: float(f"{v:.6g}") for k, v in results.items()}
    width = max(map(len, results))
    for key, value in results.items():
        print(f"{key:<{width}}  {value:>12.6g}")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    write_file_atomic(OUT, json.dumps(results, indent=2) + "\n")
    print(f"wrote {OUT.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
