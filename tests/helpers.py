"""Exact-state closed loops for tests (no sensor noise): plant + a torque law."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sensorless.core.planar2r import Planar2R
from sensorless.sim.obstacles import CircleObstacle
from sensorless.sim.plant import Planar2RPlant, closed_loop


@dataclass
class Trace:
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    tau_c: np.ndarray
    link: np.ndarray
    d: np.ndarray
    normal_force: np.ndarray


def simulate(
    model: Planar2R,
    obstacles: tuple[CircleObstacle, ...],
    q0: np.ndarray,
    law: Callable[[float, np.ndarray, np.ndarray], np.ndarray],
    duration: float,
    Ts: float = 1e-3,
    substeps: int = 4,
) -> Trace:
    """Run ``tau_k = law(t_k, q_k, qd_k)`` on the true state through the simulator's one loop;
    log every control sample."""
    plant = Planar2RPlant(model, obstacles, q0, np.zeros(2), Ts / substeps)
    N = round(duration / Ts) + 1
    out = {k: np.zeros((N, 2)) for k in ("q", "qd", "tau", "tau_c")}
    link, d, fn = np.zeros(N, int), np.full(N, np.nan), np.zeros(N)

    def control(k: int, t: float) -> np.ndarray:
        c = plant.contact()
        tau = law(t, plant.q, plant.qd)
        out["q"][k], out["qd"][k], out["tau"][k], out["tau_c"][k] = plant.q, plant.qd, tau, c.tau_c
        link[k], d[k], fn[k] = c.link, c.d, c.normal_force
        return tau

    closed_loop(plant, control, N, Ts)
    return Trace(np.arange(N) * Ts, out["q"], out["qd"], out["tau"], out["tau_c"], link, d, fn)


def pd_gravity(model: Planar2R, q_d: np.ndarray, kp: float = 2.0, kd: float = 0.2):
    """``τ = kp (q_d − q) − kd q̇ + g(q)`` [N·m] — a holding law."""
    return lambda t, q, qd: kp * (q_d - q) - kd * qd + model.g(q)


# Arm stretched horizontally along +x at q = (π/2, 0); these discs press into one link each.
STRETCHED = np.array([np.pi / 2, 0.0])
DISC_ON_LINK1 = CircleObstacle(center=(0.08, 0.06), radius=0.07, stiffness=50.0)
DISC_ON_LINK2 = CircleObstacle(center=(0.35, 0.08), radius=0.09, stiffness=50.0)
