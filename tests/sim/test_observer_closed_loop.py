"""The core against the simulated 2R plant (closed loop, plant truth as the reference)."""

from __future__ import annotations

import numpy as np
import pytest

from sensorless.core.observer import run_observer
from sensorless.core.planar2r import Planar2R

from helpers import DISC_ON_LINK1, DISC_ON_LINK2, STRETCHED, pd_gravity, simulate


def test_residual_zero_in_free_motion_with_exact_states(model: Planar2R) -> None:
    # Swinging arm, no contact. The only error is the trapezoidal quadrature of α over one
    # sample, Δt³/12 |α̈| per step, forgotten at rate K: |r| ≲ Δt²/12 max|α̈| (steady state).
    law = lambda t, q, qd: np.array([0.05 * np.sin(3 * t), -0.02 * np.cos(5 * t)])  # noqa: E731
    tr = simulate(model, (), np.array([2.0, -1.0]), law, 2.0)
    dt = 1e-3
    r = run_observer(model, 50.0, tr.t, tr.q, tr.qd, tr.tau)
    alpha = np.array([model.alpha(q, qd) for q, qd in zip(tr.q, tr.qd, strict=True)])
    alpha_dd = np.abs(np.diff(alpha, 2, axis=0)).max() / dt**2
    assert np.abs(tr.qd).max() > 3.0  # a real test of the α terms
    assert np.abs(r).max() <= 2.0 * dt**2 / 12 * alpha_dd  # factor 2: peak vs steady state
    assert np.abs(r).max() < 1e-4


@pytest.mark.parametrize("disc", [DISC_ON_LINK1, DISC_ON_LINK2])
def test_residual_equals_contact_torque_in_steady_contact(model: Planar2R, disc) -> None:
    tr = simulate(model, (disc,), STRETCHED, pd_gravity(model, STRETCHED), 3.0)
    r = run_observer(model, 50.0, tr.t, tr.q, tr.qd, tr.tau)
    settled = tr.t > 2.5
    assert np.all(tr.link[settled] > 0)
    assert np.abs(tr.tau_c[settled]).max() > 0.002  # a contact torque worth measuring
    np.testing.assert_allclose(r[settled], tr.tau_c[settled], atol=1e-6)


def test_residual_tracks_first_order_filtered_contact_torque_during_impact(model: Planar2R) -> None:
    # eq. (7): r = K/(s+K) τ_c, also while τ_c varies. Filter the true τ_c exactly (ZOH).
    law = pd_gravity(model, STRETCHED + np.array([0.3, 0.0]), kp=1.0, kd=0.02)
    tr = simulate(model, (DISC_ON_LINK2,), np.array([1.0, 0.0]), law, 1.5)
    K = 50.0
    r = run_observer(model, K, tr.t, tr.q, tr.qd, tr.tau)
    phi = np.exp(-K * 1e-3)
    ref = np.zeros_like(r)
    for k in range(1, tr.t.size):
        mean_tau_c = 0.5 * (tr.tau_c[k - 1] + tr.tau_c[k])
        ref[k] = phi * ref[k - 1] + (1 - phi) * mean_tau_c
    assert np.abs(tr.tau_c).max() > 0.05
    np.testing.assert_allclose(r, ref, atol=2e-3 * np.abs(tr.tau_c).max())
