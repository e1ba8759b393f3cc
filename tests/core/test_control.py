"""Computed torque and the hybrid force/motion law (eqs. 11–17) on the exact plant."""

from __future__ import annotations

import numpy as np
import pytest

from sensorless.core.control import (
    ComputedTorqueController,
    HybridForceMotionController,
    HybridGains,
    tangent_basis,
)
from sensorless.core.planar2r import Planar2R

PAPER_GAINS = HybridGains(K_Ps=2.0, K_Is=1.0, K_Pf=0.01, K_If=0.1, r_min=0.005)


def test_tangent_basis_is_orthonormal_and_continuous() -> None:
    rng = np.random.default_rng(1)
    for n in (2, 3, 7):
        r = rng.normal(size=n)
        r /= np.linalg.norm(r)
        T = tangent_basis(r)
        np.testing.assert_allclose(T.T @ T, np.eye(n - 1), atol=1e-13)
        np.testing.assert_allclose(r @ T, 0.0, atol=1e-13)
        r2 = r + 1e-3 * rng.normal(size=n)
        r2 /= np.linalg.norm(r2)
        T2 = tangent_basis(r2, T)
        np.testing.assert_allclose(r2 @ T2, 0.0, atol=1e-13)
        assert np.linalg.norm(T2 - T) < 1e-2  # follows the previous basis, no sign flips
        # the stated sign rule: (r̂, T) right-handed, for r̂ on either side of e_n
        assert np.linalg.det(np.column_stack([r, T])) == pytest.approx(1.0, abs=1e-12)
        assert np.linalg.det(np.column_stack([-r, tangent_basis(-r)])) == pytest.approx(1.0)
    np.testing.assert_allclose(tangent_basis(np.array([0.6, 0.8])), [[-0.8], [0.6]])


def test_small_residual_holds_direction_without_spike(model: Planar2R) -> None:
    ctrl = HybridForceMotionController(model, PAPER_GAINS)
    with pytest.raises(ValueError, match="r_min"):
        ctrl.reset(np.array([1e-4, 0.0]))
    q, qd = np.array([1.7, -1.1]), np.zeros(2)
    ctrl.reset(np.array([-0.06, -0.04]))
    a = ctrl.update(1e-3, q, qd, np.array([-0.06, -0.04]), np.zeros(1), np.zeros(1), 0.1)
    for r in (np.array([1e-12, 0.0]), np.zeros(2)):
        b = ctrl.update(1e-3, q, qd, r, np.zeros(1), np.zeros(1), 0.1)
        assert b.direction_held and np.all(np.isfinite(b.tau))
        np.testing.assert_array_equal(b.r_hat, a.r_hat)
        # only the force term changes, by at most (1 − K_Pf) Δf plus the integral step
        assert np.linalg.norm(b.tau - a.tau) < 0.1


def test_bad_reference_shape_named(model: Planar2R) -> None:
    ctrl = HybridForceMotionController(model, PAPER_GAINS)
    ctrl.reset(np.array([-0.06, -0.04]))
    with pytest.raises(ValueError, match=r"s_d and sd_dot must have shape \(1,\)"):
        ctrl.update(
            1e-3, np.zeros(2), np.zeros(2), np.array([-0.06, -0.04]), np.zeros(2), np.zeros(2), 0.1
        )


def test_bad_gains_named() -> None:
    with pytest.raises(ValueError, match=r"HybridGains\.K_If"):
        HybridGains(K_Ps=2.0, K_Is=1.0, K_Pf=0.01, K_If=0.0, r_min=0.005)
    with pytest.raises(ValueError, match="Kd must be > 0"):
        ComputedTorqueController(Planar2R(), 9.0, [1.0, -1.0], [0.0, 0.0])
