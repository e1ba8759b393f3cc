"""The core against the simulated 2R plant (closed loop, plant truth as the reference)."""

from __future__ import annotations

import numpy as np
import pytest

from sensorless.core.control import (
    ComputedTorqueController,
    HybridForceMotionController,
    HybridGains,
)
from sensorless.core.planar2r import Planar2R
from sensorless.sim.obstacles import CircleObstacle
from sensorless.sim.plant import Planar2RPlant

from helpers import pd_gravity, simulate

PAPER_GAINS = HybridGains(K_Ps=2.0, K_Is=1.0, K_Pf=0.01, K_If=0.1, r_min=0.005)
PAPER_DISC = CircleObstacle(center=(0.4, 0.0), radius=0.2, stiffness=50.0)


def test_computed_torque_gives_linear_error_dynamics(model: Planar2R) -> None:
    # With the exact model CT gives ë = −Kd ė − Kp e; critically damped: e = e0 (1 + ωt) e^{−ωt}.
    # The torque is held over each sample (ZOH) while M, c, g move, so the sampled loop
    # differs by O(Δt): the error must shrink 4× when Δt does, and be small at 0.25 ms.
    w = np.array([3.0, 8.0])
    q_d = np.array([np.pi / 2, 0.3])
    ct = ComputedTorqueController(model, w**2, 2 * w, q_d)
    errors = []
    for Ts in (1e-3, 2.5e-4):
        tr = simulate(model, (), np.zeros(2), lambda t, q, qd: ct.update(q, qd), 1.0, Ts, 4)
        expected = q_d * (1 + w * tr.t[:, None]) * np.exp(-w * tr.t[:, None])
        errors.append(np.abs(q_d - tr.q - expected).max())
    assert errors[0] / errors[1] == pytest.approx(4.0, rel=0.1)
    assert errors[1] < 1e-3


def test_computed_torque_tracks_a_trajectory(model: Planar2R) -> None:
    # started on the reference, the exact-model CT error stays at the O(Δt) sampling level,
    # while the same law without feed-forward (regulation to the moving set point) lags
    w = np.array([6.0, 6.0])
    ct = ComputedTorqueController(model, w**2, 2 * w, np.zeros(2))

    def ref(t: float):  # q_d = 0.5 (1 − cos t): starts at rest at q = 0
        one = np.ones(2)
        return (0.5 * (1 - np.cos(t)) * one, 0.5 * np.sin(t) * one, 0.5 * np.cos(t) * one)

    tr = simulate(model, (), np.zeros(2), lambda t, q, qd: ct.update(q, qd, ref(t)), 2.0, 2.5e-4, 4)
    q_ref = 0.5 * (1 - np.cos(tr.t))[:, None]
    assert np.abs(tr.q - q_ref).max() < 2e-3
    ct_lag = ComputedTorqueController(model, w**2, 2 * w, np.zeros(2))

    def regulate(t, q, qd):
        ct_lag.q_d = ref(t)[0]
        return ct_lag.update(q, qd)

    lag = simulate(model, (), np.zeros(2), regulate, 2.0, 2.5e-4, 4)
    assert np.abs(lag.q - q_ref).max() > 20 * np.abs(tr.q - q_ref).max()


def _hybrid_run(model: Planar2R, residual: str, duration: float = 15.0):
    """Settle on the paper's disc under PD, then hybrid control from t = 3 s."""
    plant = Planar2RPlant(model, (PAPER_DISC,), np.array([1.0, 0.0]), np.zeros(2), 2.5e-4)
    hold = pd_gravity(model, np.array([1.7, -1.1]))
    ctrl = HybridForceMotionController(model, PAPER_GAINS)
    Ts, K = 1e-3, 50.0
    phi = np.exp(-K * Ts)
    r_ideal = np.zeros(2)
    out = []
    t0 = 3.0
    for k in range(round(duration / Ts)):
        t = k * Ts
        c = plant.contact()
        r_ideal = phi * r_ideal + (1 - phi) * c.tau_c  # eq. (7): a perfect observer
        r = r_ideal if residual == "ideal" else c.tau_c
        if t < t0:
            tau = hold(t, plant.q, plant.qd)
        else:
            if k == round(t0 / Ts):
                ctrl.reset(r)
            w = 0.2 * np.pi
            s_d, sd_dot = 0.2 * np.sin(w * (t - t0)), 0.2 * w * np.cos(w * (t - t0))
            cmd = ctrl.update(Ts, plant.q, plant.qd, r, np.array([s_d]), np.array([sd_dot]), 0.1)
            tau = cmd.tau
            out.append((t, np.linalg.norm(c.tau_c), cmd.s[0], s_d, c.link))
        plant.step(tau, Ts)
    return np.array(out)


def test_hybrid_law_regulates_f_and_tracks_s_with_ideal_residual(model: Planar2R) -> None:
    L = _hybrid_run(model, "ideal")
    settled = L[:, 0] > 9.0
    assert np.all(L[:, 4] == 2)  # contact never lost
    assert np.mean(L[settled, 1]) == pytest.approx(0.1, rel=0.02)  # true ‖τ_c‖, not ‖r‖
    assert np.sqrt(np.mean((L[settled, 2] - L[settled, 3]) ** 2)) < 0.03


def test_hybrid_law_needs_the_residual_lag_for_damping(model: Planar2R) -> None:
    # With f = ‖τ_c‖ exact, eqs. (15)–(17) leave the normal dynamics of a compliant contact
    # as m s³ + K_Pf k s + K_If k = 0 (no s² term: undamped and unstable); the observer's
    # first-order lag (eq. 7) supplies the damping k/K. Fed exact τ_c, contact is lost.
    L = _hybrid_run(model, "exact", duration=9.0)
    assert np.any(L[:, 4] == 0)
