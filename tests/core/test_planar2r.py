"""Dynamics identities of the analytic 2R model, against independent derivations."""

from __future__ import annotations

import numpy as np
import pytest

from sensorless.core.planar2r import Planar2R, Planar2RParams

RNG = np.random.default_rng(12345)
STATES = [(RNG.uniform(-np.pi, np.pi, 2), RNG.uniform(-3, 3, 2)) for _ in range(8)]


def _fd_M(model: Planar2R, q: np.ndarray, i: int, h: float = 1e-6) -> np.ndarray:
    e = np.zeros(2)
    e[i] = h
    return (model.M(q + e) - model.M(q - e)) / (2 * h)


def test_M_at_stretched_arm_matches_hand_derivation(model: Planar2R) -> None:
    p = model.params
    # q2 = 0: link-2 CoM at l1 + h2 from joint 1 (parallel axis theorem)
    M = model.M(np.array([0.3, 0.0]))
    assert M[0, 0] == pytest.approx(
        p.I1 + p.m1 * p.h1**2 + p.I2 + p.m2 * (p.l1 + p.h2) ** 2, rel=1e-12
    )
    assert M[0, 1] == pytest.approx(p.I2 + p.m2 * p.h2 * (p.l1 + p.h2), rel=1e-12)
    assert M[1, 1] == pytest.approx(p.I2 + p.m2 * p.h2**2, rel=1e-12)


@pytest.mark.parametrize(("q", "qd"), STATES)
def test_M_equals_sum_of_link_jacobian_inertias(
    model: Planar2R, q: np.ndarray, qd: np.ndarray
) -> None:
    # M = Σ m_k J_vkᵀ J_vk + I_k J_ωkᵀ J_ωk, from point Jacobians at the centres of mass
    p = model.params
    J1 = model.jacobian(q, 1, p.h1)
    J2 = model.jacobian(q, 2, p.h2)
    Jw1, Jw2 = np.array([[1.0, 0.0]]), np.array([[1.0, 1.0]])
    M = p.m1 * J1.T @ J1 + p.I1 * Jw1.T @ Jw1 + p.m2 * J2.T @ J2 + p.I2 * Jw2.T @ Jw2
    np.testing.assert_allclose(model.M(q), M, rtol=0, atol=1e-14)


@pytest.mark.parametrize(("q", "qd"), STATES)
def test_M_symmetric_positive_definite(model: Planar2R, q: np.ndarray, qd: np.ndarray) -> None:
    M = model.M(q)
    np.testing.assert_array_equal(M, M.T)
    assert np.all(np.linalg.eigvalsh(M) > 0)


@pytest.mark.parametrize(("q", "qd"), STATES)
def test_Mdot_minus_2C_skew(model: Planar2R, q: np.ndarray, qd: np.ndarray) -> None:
    Mdot = _fd_M(model, q, 0) * qd[0] + _fd_M(model, q, 1) * qd[1]
    S = Mdot - 2 * model.C(q, qd)
    np.testing.assert_allclose(S + S.T, 0, atol=1e-9)  # FD of M: error ~1e-10


@pytest.mark.parametrize(("q", "qd"), STATES)
def test_alpha_against_finite_differences_of_M(
    model: Planar2R, q: np.ndarray, qd: np.ndarray
) -> None:
    expected = model.g(q) - 0.5 * np.array([qd @ _fd_M(model, q, i) @ qd for i in range(2)])
    np.testing.assert_allclose(model.alpha(q, qd), expected, atol=1e-9)  # eq. (4); FD error
    np.testing.assert_allclose(model.alpha(q, qd), model.g(q) - model.C(q, qd).T @ qd, atol=1e-14)


@pytest.mark.parametrize(("q", "qd"), STATES)
def test_gravity_is_gradient_of_potential(model: Planar2R, q: np.ndarray, qd: np.ndarray) -> None:
    h = 1e-6
    grad = [
        (model.potential_energy(q + h * e) - model.potential_energy(q - h * e)) / (2 * h)
        for e in np.eye(2)
    ]
    np.testing.assert_allclose(model.g(q), grad, atol=1e-9)


@pytest.mark.parametrize(("q", "qd"), STATES)
def test_forward_dynamics_inverts_eq1(model: Planar2R, q: np.ndarray, qd: np.ndarray) -> None:
    tau = np.array([0.3, -0.1])
    qdd = model.forward_dynamics(q, qd, tau)
    np.testing.assert_allclose(
        model.M(q) @ qdd + model.coriolis(q, qd) + model.g(q), tau, atol=1e-13
    )
    np.testing.assert_allclose(model.coriolis(q, qd), model.C(q, qd) @ qd, atol=1e-15)
    np.testing.assert_allclose(model.momentum(q, qd), model.M(q) @ qd, atol=1e-15)


@pytest.mark.parametrize(("link", "d"), [(1, 0.05), (1, 0.1492), (2, 0.0), (2, 0.2), (2, 0.381)])
def test_point_jacobian_against_finite_differences(model: Planar2R, link: int, d: float) -> None:
    q = np.array([0.7, -0.4])
    h = 1e-6
    J = np.column_stack(
        [
            (model.point(q + h * e, link, d) - model.point(q - h * e, link, d)) / (2 * h)
            for e in np.eye(2)
        ]
    )
    np.testing.assert_allclose(model.jacobian(q, link, d), J, atol=1e-9)


def test_downward_equilibrium_and_tip_position(model: Planar2R) -> None:
    np.testing.assert_allclose(model.g(np.zeros(2)), 0.0, atol=1e-15)
    tip = model.joint_position(np.array([np.pi / 2, 0.0]), 3)
    np.testing.assert_allclose(tip, [0.1492 + 0.381, 0.0], atol=1e-15)


def test_eq10_structure_of_link2_contact_torque(model: Planar2R) -> None:
    # τ_c = J_cᵀ ⁰R₂ ²F = (l1 s2 Fx + (l1 c2 + d2) Fy, d2 Fy)  — eq. (10)
    q, d2, F2 = np.array([0.9, 0.5]), 0.2, np.array([0.3, -0.7])
    tau = model.jacobian(q, 2, d2).T @ model.R(q, 2) @ F2
    l1 = model.params.l1
    expected = [l1 * np.sin(q[1]) * F2[0] + (l1 * np.cos(q[1]) + d2) * F2[1], d2 * F2[1]]
    np.testing.assert_allclose(tau, expected, atol=1e-15)


@pytest.mark.parametrize("field", ["m1", "l2", "I1", "h2"])
def test_bad_parameters_name_the_field(field: str) -> None:
    with pytest.raises(ValueError, match=field):
        Planar2RParams(**{field: -1.0})


def test_bad_link_point(model: Planar2R) -> None:
    with pytest.raises(ValueError, match="link must be 1 or 2"):
        model.jacobian(np.zeros(2), 3, 0.1)
    with pytest.raises(ValueError, match=r"d must lie in \[0, 0.381\]"):
        model.point(np.zeros(2), 2, 0.5)
