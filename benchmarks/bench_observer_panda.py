"""Observer update for the 7-joint Panda next to the raw Pinocchio calls it needs.

Both are measured in the same run; prints µs per sample and their ratio.
Run: ``.venv/bin/python benchmarks/bench_observer_panda.py``. Not a test.
"""

from __future__ import annotations

import time

import numpy as np
import pinocchio as pin

from sensorless.core.observer import MomentumObserver
from sensorless.core.pinocchio_model import PinocchioModel
from sensorless.robots import example_robot_data_urdf


def _us(fn, n: int = 20000) -> float:
    for _ in range(200):
        fn()
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n * 1e6


def main() -> None:
    arm = PinocchioModel(
        example_robot_data_urdf("panda_description/urdf/panda.urdf"),
        {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0},
    )
    m, d = arm.model, arm.data
    rng = np.random.default_rng(0)
    q, qd, tau = rng.uniform(-1, 1, 7), rng.uniform(-1, 1, 7), rng.uniform(-1, 1, 7)

    m0, d0 = arm.without_gravity()
    zero = np.zeros(arm.n)

    def raw() -> None:  # exactly the Pinocchio work of one update: M q̇, C, g
        pin.rnea(m0, d0, q, zero, qd)
        pin.computeCoriolisMatrix(m, d, q, qd)
        pin.computeGeneralizedGravity(m, d, q)

    obs = MomentumObserver(arm, 50.0)
    obs.reset(0.0, q, qd)
    clock = [0.0]

    def update() -> None:
        clock[0] += 1e-3
        obs.update(clock[0], q, qd, tau)

    t_raw, t_obs = _us(raw), _us(update)
    print(f"raw Pinocchio calls (rnea M q̇, Coriolis, gravity)  : {t_raw:6.2f} µs")
    print(f"MomentumObserver.update (7 joints)                  : {t_obs:6.2f} µs")
    print(f"ratio observer / raw                                : {t_obs / t_raw:6.2f}")


if __name__ == "__main__":
    main()
