"""Cost of `sensorless identify` on the UR10e's Fourier logs — the seven of
../shared/data/ur10e where it is, else the three of examples/ur10e/data —, against a
baseline measured in the same run: reading and filtering those logs, then the ordinary
least squares over the same regressor (what any identification pays before it asks for
physical consistency). Identify also chooses each joint's friction law on folds of the logs
and fits the chosen model once per fold. The aim: under 60 s on the 2-core machine.

    .venv/bin/python benchmarks/bench_identify.py
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from sensorless.core.model_id import regressor
from sensorless.offline.identify import CUTOFF_HZ, identify_logs, samples
from sensorless.offline.robot import load_robot

EX = Path(__file__).resolve().parents[1] / "examples" / "ur10e"
SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "ur10e"


def main() -> None:
    cfg = load_robot(EX / "robot.toml")
    data = SHARED if SHARED.is_dir() else EX / "data"
    paths = sorted(str(p) for p in data.glob("moving_*.csv"))
    t0 = time.perf_counter()
    model = cfg.build_model(identified=False)
    runs = [samples(cfg, model, p, CUTOFF_HZ) for p in paths]
    q, qd, qdd, tau = (np.vstack([getattr(s, k) for s in runs]) for k in ("q", "qd", "qdd", "tau"))
    Y = regressor(model, q, qd, qdd).reshape(-1, 10 * model.n)
    np.linalg.lstsq(Y, tau.ravel(), rcond=None)
    base = time.perf_counter() - t0
    t0 = time.perf_counter()
    est, summary, _ = identify_logs(cfg, paths, [])
    full = time.perf_counter() - t0
    print(f"identify, UR10e, {len(paths)} logs, {summary['samples']} samples:"
          f" {full:5.1f} s (aim: under 60 s); prior {est.prior:g}")  # fmt: skip
    print(f"baseline (read, filter, ordinary least squares): {base:5.1f} s")
    print(f"ratio identify / baseline: {full / base:5.2f}")


if __name__ == "__main__":
    main()
