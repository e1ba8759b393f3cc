"""Identification by eqs. (9)–(10): algebraic round trips and the simulated plant's truth."""

from __future__ import annotations

import numpy as np
import pytest

from sensorless.core.identification import (
    NotIdentifiable,
    identify_link1,
    identify_link2_end_effector,
    identify_link2_tangential,
)
from sensorless.core.planar2r import Planar2R

Q = np.array([1.2, -0.8])


def _tau(model: Planar2R, link: int, d: float, F_link: np.ndarray) -> np.ndarray:
    return model.jacobian(Q, link, d).T @ model.R(Q, link) @ F_link  # eq. (2)


def test_link1_gives_only_d1_times_normal_force(model: Planar2R) -> None:
    tau = _tau(model, 1, 0.1, np.array([0.4, -0.3]))
    assert tau[1] == 0.0
    assert identify_link1(tau).d1_Fy == pytest.approx(0.1 * -0.3, abs=1e-15)


def test_link2_end_effector_recovers_both_components(model: Planar2R) -> None:
    F = np.array([0.25, -0.6])
    got = identify_link2_end_effector(model, Q, _tau(model, 2, model.params.l2, F))
    assert (got.Fx, got.Fy, got.d2) == pytest.approx((F[0], F[1], model.params.l2), abs=1e-12)


def test_link2_tangential_recovers_distance_and_force(model: Planar2R) -> None:
    got = identify_link2_tangential(model, Q, _tau(model, 2, 0.21, np.array([0.0, 0.8])))
    assert (got.d2, got.Fy) == pytest.approx((0.21, 0.8), abs=1e-12)


def test_singular_configurations_are_reported(model: Planar2R) -> None:
    with pytest.raises(NotIdentifiable, match="sin q2"):
        identify_link2_end_effector(model, np.array([1.0, 0.0]), np.array([0.1, 0.05]))
    with pytest.raises(NotIdentifiable, match="normal force"):
        identify_link2_tangential(model, Q, np.zeros(2))
    with pytest.raises(NotIdentifiable, match="cos q2"):
        identify_link2_tangential(model, np.array([0.0, np.pi / 2]), np.array([0.1, 0.05]))


def test_point_force_least_squares_round_trip_on_urdf_arm() -> None:
    from sensorless.core.identification import identify_point_force
    from sensorless.core.pinocchio_model import PinocchioModel
    from sensorless.robots import PLANAR_2R_URDF

    pm = PinocchioModel(PLANAR_2R_URDF)
    q = np.array([1.1, -0.7])
    J = pm.point_jacobian(q, "link2", np.array([0.0, 0.0, -0.25]))[[0, 2]]  # planar rows
    F = np.array([0.3, -0.45])
    got = identify_point_force(J, J.T @ F)
    np.testing.assert_allclose(got.force, F, atol=1e-12)
    assert got.rank == 2 and got.residual_norm < 1e-14
    # link 1 only moves joint 1: J_cᵀ has rank 1, the 2-D force is not identifiable
    J1 = pm.point_jacobian(q, "link1", np.array([0.0, 0.0, -0.1]))[[0, 2]]
    with pytest.raises(NotIdentifiable, match="rank"):
        identify_point_force(J1, J1.T @ F)


def test_locate_contact_on_link2_from_residual_alone(model: Planar2R) -> None:
    from sensorless.core.identification import locate_contact

    q = np.array([1.2, -0.6])
    R2 = model.R(q, 2)
    normal = R2[:, 1]  # frictionless force normal to link 2 (its y axis)
    grid = np.linspace(0.01, model.params.l2, 200)
    J = [model.jacobian(q, 2, d) for d in grid]
    true_k = 87
    r = J[true_k].T @ (0.6 * normal)
    got = locate_contact(r, J, [normal] * grid.size, tolerance=1e-9, neighbourhood=set())
    assert got.index == true_k and got.force == pytest.approx(0.6, rel=1e-12)
    assert got.ambiguous == ()
    # a normal force on link 1 never moves joint 2: every link-1 point explains r equally
    J1 = [model.jacobian(q, 1, d) for d in np.linspace(0.02, model.params.l1, 20)]
    n1 = model.R(q, 1)[:, 1]
    r1 = J1[5].T @ (0.4 * n1)
    got1 = locate_contact(r1, J1, [n1] * 20, tolerance=1e-3)
    assert len(got1.ambiguous) > 0  # eq. (9): only d1·F_y is identifiable — reported
