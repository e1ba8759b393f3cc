"""Per-sample cost of the live-robot loop (`CollisionMonitor.step`, 6 joints, state-dependent
two-level thresholds) replaying a real UR10e log, against a baseline measured in the same
run: the Pinocchio calls one observer update needs (M q̇ by RNEA, Coriolis matrix, gravity).

    .venv/bin/python benchmarks/bench_monitor_ur10e.py
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from sensorless.offline.calibration import CalibrationSettings, calibrate
from sensorless.offline.logfile import read_log
from sensorless.offline.replay import monitor_for
from sensorless.offline.robot import load_robot
from sensorless.offline.signals import signals

EX = Path(__file__).resolve().parents[1] / "examples" / "ur10e"
CAL = ["static_pose_p1.csv", "moving_20_02_05-20sec_12harm.csv"]
LOG = EX / "data" / "collision_push_pose_1.csv"


def main() -> None:
    cfg = load_robot(EX / "robot.toml")
    model = cfg.build_model()
    th = calibrate(
        cfg, model, [signals(cfg, model, EX / "data" / f) for f in CAL], CalibrationSettings()
    )
    log = read_log(LOG, cfg.log)
    tau = cfg.spec.torque_from(log.effort)
    costs = []
    for _ in range(3):
        mon = monitor_for(cfg, th, float(np.median(np.diff(log.t))))
        for k in range(len(log.t)):
            t0 = time.perf_counter()
            mon.step(log.t[k], log.q[k], log.qd[k], tau[k - 1] if k else tau[0])
            costs.append(time.perf_counter() - t0)
    m, d = model.model, model.data
    zero = np.zeros(model.n)
    base = []
    for q, v in zip(log.q, log.qd, strict=True):
        t0 = time.perf_counter()
        pin.rnea(m, d, q, zero, v)
        pin.computeCoriolisMatrix(m, d, q, v)
        pin.computeGeneralizedGravity(m, d, q)
        base.append(time.perf_counter() - t0)
    us, b = np.asarray(costs) * 1e6, np.asarray(base) * 1e6
    print(f"CollisionMonitor.step, 6 joints, two-level thresholds, {len(log.t)} samples x 3")
    p99 = np.percentile(us, 99)
    print(f"  median {np.median(us):6.1f} µs   p99 {p99:6.1f} µs   max {us.max():7.1f} µs")
    print(f"baseline (Pinocchio calls of one observer update): median {np.median(b):6.1f} µs")
    print(f"ratio monitor / baseline (median): {np.median(us) / np.median(b):5.2f}")


if __name__ == "__main__":
    main()
