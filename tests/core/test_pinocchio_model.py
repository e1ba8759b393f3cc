"""The Pinocchio model of the shipped 2R URDF against the analytic 2R model (1e-10)."""

from __future__ import annotations

import numpy as np
import pytest

from sensorless.core.pinocchio_model import JointFriction, PinocchioModel
from sensorless.core.planar2r import Planar2R
from sensorless.robots import PLANAR_2R_URDF

RNG = np.random.default_rng(2024)
STATES = [(RNG.uniform(-np.pi, np.pi, 2), RNG.uniform(-3, 3, 2)) for _ in range(10)]


@pytest.fixture(scope="module")
def pmodel() -> PinocchioModel:
    return PinocchioModel(PLANAR_2R_URDF)


@pytest.mark.parametrize(("q", "qd"), STATES)
def test_dynamics_agree_with_analytic(pmodel, model: Planar2R, q, qd) -> None:
    np.testing.assert_allclose(pmodel.M(q), model.M(q), rtol=0, atol=1e-10)
    np.testing.assert_allclose(pmodel.g(q), model.g(q), rtol=0, atol=1e-10)
    np.testing.assert_allclose(pmodel.C(q, qd), model.C(q, qd), rtol=0, atol=1e-10)
    np.testing.assert_allclose(pmodel.alpha(q, qd), model.alpha(q, qd), rtol=0, atol=1e-10)


@pytest.mark.parametrize(("link", "d"), [(1, 0.07), (1, 0.1492), (2, 0.0), (2, 0.2), (2, 0.381)])
def test_point_jacobians_agree_with_analytic(pmodel, model: Planar2R, link: int, d: float) -> None:
    q = np.array([0.8, -0.6])
    point = np.array([0.0, 0.0, -d])  # link k points along −z of its frame
    J = pmodel.point_jacobian(q, f"link{link}", point)
    # analytic base frame (x, y) is the URDF's (x, z); nothing moves along y
    np.testing.assert_allclose(J[[0, 2]], model.jacobian(q, link, d), rtol=0, atol=1e-10)
    np.testing.assert_allclose(J[1], 0.0, atol=1e-12)
    p = pmodel.point_position(q, f"link{link}", point)
    np.testing.assert_allclose(p[[0, 2]], model.point(q, link, d), atol=1e-12)


@pytest.mark.parametrize(("q", "qd"), STATES[:4])
def test_alpha_against_finite_differences_of_M(pmodel, q, qd) -> None:
    h = 1e-6
    dM = [(pmodel.M(q + h * e) - pmodel.M(q - h * e)) / (2 * h) for e in np.eye(2)]
    expected = pmodel.g(q) - 0.5 * np.array([qd @ dMi @ qd for dMi in dM])
    np.testing.assert_allclose(pmodel.alpha(q, qd), expected, atol=1e-8)  # FD error ~h²


def test_armature_and_friction_enter_M_and_alpha(model: Planar2R) -> None:
    fr = JointFriction(viscous=(0.1, 0.2), coulomb=(0.05, 0.0), offset=(0.01, -0.02))
    pm = PinocchioModel(PLANAR_2R_URDF, armature=[1e-3, 2e-3], friction=fr)
    q, qd = np.array([0.4, 0.1]), np.array([0.5, -0.3])
    np.testing.assert_allclose(pm.M(q), model.M(q) + np.diag([1e-3, 2e-3]), atol=1e-12)
    tau_f = np.array([0.1 * 0.5 + 0.05 * np.tanh(50.0) + 0.01, 0.2 * -0.3 - 0.02])
    np.testing.assert_allclose(pm.alpha(q, qd), model.alpha(q, qd) + tau_f, atol=1e-12)


def test_locked_joint_reduces_the_model(model: Planar2R) -> None:
    pm = PinocchioModel(PLANAR_2R_URDF, locked_joints={"joint2": 0.0})
    assert pm.n == 1
    # arm locked straight: link 2 becomes part of link 1 (parallel axis theorem)
    np.testing.assert_allclose(
        pm.M(np.array([0.3])), model.M(np.array([0.3, 0.0]))[:1, :1], atol=1e-12
    )


def test_bad_input() -> None:
    with pytest.raises(FileNotFoundError, match="URDF not found"):
        PinocchioModel("/nonexistent/robot.urdf")
    with pytest.raises(ValueError, match="locked joint 'elbow' is not in"):
        PinocchioModel(PLANAR_2R_URDF, locked_joints={"elbow": 0.0})
    with pytest.raises(ValueError, match="armature must be 2 values"):
        PinocchioModel(PLANAR_2R_URDF, armature=[1.0])
    with pytest.raises(ValueError, match="frame 'hand' is not in the model"):
        PinocchioModel(PLANAR_2R_URDF).point_jacobian(np.zeros(2), "hand", np.zeros(3))
