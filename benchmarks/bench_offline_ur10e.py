"""Offline analysis throughput on a 6-joint log (UR10e), next to the raw Pinocchio calls the
observer needs (RNEA for M q̇, Coriolis matrix, gravity), measured in the same run.

The 50 s moving log is tiled ten times for the batch timings. Run:
``.venv/bin/python benchmarks/bench_offline_ur10e.py``. Not a test.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from sensorless.core.batch import residual_batch
from sensorless.core.observer import run_observer
from sensorless.offline.analysis import CalibrationSettings, calibrate, find_events, signals
from sensorless.offline.robot import load_robot

EX = Path(__file__).resolve().parents[1] / "examples" / "ur10e"


def main() -> None:
    cfg = load_robot(EX / "robot.toml")
    model = cfg.build_model()
    log = EX / "data" / "moving_20_02_12-50sec_12harm.csv"
    run = signals(cfg, model, log)
    N = len(run.t)
    tiles = 10
    t = np.concatenate([run.t + k * (run.t[-1] + 0.01) for k in range(tiles)])
    q, qd, tau = (np.tile(a, (tiles, 1)) for a in (run.log.q, run.qd, run.tau))
    m, d = model.model, model.data
    m0, d0 = model.without_gravity()
    zero = np.zeros(model.n)

    t0 = time.perf_counter()
    for k in range(len(t)):
        pin.rnea(m0, d0, q[k], zero, qd[k])
        pin.computeCoriolisMatrix(m, d, q[k], qd[k])
        pin.computeGeneralizedGravity(m, d, q[k])
    raw = len(t) / (time.perf_counter() - t0)

    t0 = time.perf_counter()
    residual_batch(model, cfg.observer.K, t, q, qd, tau)
    batch = len(t) / (time.perf_counter() - t0)

    t0 = time.perf_counter()
    run_observer(model, cfg.observer.K, t[:N], q[:N], qd[:N], tau[:N])
    per_sample = N / (time.perf_counter() - t0)

    th = calibrate(cfg, model, [run], CalibrationSettings())
    t0 = time.perf_counter()
    full = signals(cfg, model, log)
    find_events(full, th.levels(full.qd, full.qdd, full.load), th.collision_factor)
    end_to_end = N / (time.perf_counter() - t0)

    print(f"raw Pinocchio calls (rnea, Coriolis, gravity): {raw:10.0f} samples/s")
    ratio = batch / raw
    print(f"batch residual (residual_batch)               : {batch:10.0f} samples/s ({ratio:.2f}×)")
    print(f"per-sample observer (run_observer)            : {per_sample:10.0f} samples/s")
    print(f"analyze end to end (CSV read → events)        : {end_to_end:10.0f} samples/s")
    print(f"one hour at 1 kHz, batch residual             : {3.6e6 / batch:10.1f} s")


if __name__ == "__main__":
    main()
