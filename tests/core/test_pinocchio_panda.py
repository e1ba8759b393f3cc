"""Identities of the Pinocchio model on a 7-joint arm (Franka Panda, fingers locked)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from sensorless.core.pinocchio_model import PinocchioModel
from sensorless.core.surfaces import candidate_jacobians, surface_candidates
from sensorless.robots import example_robot_data_urdf

FINGERS = {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}
RNG = np.random.default_rng(77)
STATES = [(RNG.uniform(-2, 2, 7), RNG.uniform(-1.5, 1.5, 7)) for _ in range(4)]


@pytest.fixture(scope="module")
def panda() -> PinocchioModel:
    return PinocchioModel(example_robot_data_urdf("panda_description/urdf/panda.urdf"), FINGERS)


def _dM(panda: PinocchioModel, q: np.ndarray, h: float = 1e-6) -> list[np.ndarray]:
    return [(panda.M(q + h * e) - panda.M(q - h * e)) / (2 * h) for e in np.eye(panda.n)]


def test_fingers_locked(panda: PinocchioModel) -> None:
    assert panda.n == 7 and all("finger" not in j for j in panda.joint_names)


@pytest.mark.parametrize(("q", "qd"), STATES)
def test_identities(panda: PinocchioModel, q: np.ndarray, qd: np.ndarray) -> None:
    M = panda.M(q)
    np.testing.assert_array_equal(M, M.T)
    assert np.linalg.eigvalsh(M).min() > 0
    dM = _dM(panda, q)
    # α of eq. (4) against finite differences of M (central, h = 1e-6: error ~1e-10)
    expected = panda.g(q) - 0.5 * np.array([qd @ d @ qd for d in dM])
    np.testing.assert_allclose(panda.alpha(q, qd), expected, atol=1e-8)
    S = sum(d * v for d, v in zip(dM, qd, strict=True)) - 2 * panda.C(q, qd)
    np.testing.assert_allclose(S + S.T, 0.0, atol=1e-8)  # Ṁ − 2C skew
    rnea = pin.rnea(panda.model, panda.data, q, qd, np.zeros(7))
    np.testing.assert_allclose(panda.C(q, qd) @ qd + panda.g(q), rnea, atol=1e-12)


@pytest.mark.parametrize(("q", "qd"), STATES)
def test_nle_is_coriolis_plus_gravity(panda: PinocchioModel, q, qd) -> None:
    np.testing.assert_allclose(panda.nle(q, qd), panda.C(q, qd) @ qd + panda.g(q), atol=1e-10)


COLLISION_URDF = example_robot_data_urdf("panda_description/urdf/panda_collision.urdf")


@pytest.mark.parametrize("joint", [2, 4, 7])
def test_surface_candidates_lie_on_the_collision_shapes(joint: int) -> None:
    # independent reference: coal's own signed distance from each point to the link's shapes
    import coal

    arm = PinocchioModel(COLLISION_URDF, FINGERS)
    cand = surface_candidates(arm, COLLISION_URDF, joint, spacing=0.02)
    geom = pin.buildGeomFromUrdf(arm.model, str(COLLISION_URDF), pin.GeometryType.COLLISION)
    shapes = [o for o in geom.geometryObjects if o.parentJoint == joint]
    probe = coal.Sphere(1e-9)
    req, res = coal.DistanceRequest(), coal.DistanceResult()
    for p, nrm in zip(cand.points[::7], cand.normals[::7], strict=True):
        assert np.linalg.norm(nrm) == pytest.approx(1.0)
        dists = []
        for o in shapes:
            res.clear()
            tf = coal.Transform3s(np.eye(3), p)
            coal.distance(
                o.geometry,
                coal.Transform3s(o.placement.rotation, o.placement.translation),
                probe,
                tf,
                req,
                res,
            )
            dists.append(res.min_distance)
        assert min(dists) == pytest.approx(0.0, abs=1e-6)  # on one surface, inside none
        # the inward normal points into the link: a point just along it is inside a shape
        res.clear()
        inner = coal.Transform3s(np.eye(3), p + 1e-3 * nrm)
        assert (
            min(
                coal.distance(
                    o.geometry,
                    coal.Transform3s(o.placement.rotation, o.placement.translation),
                    probe,
                    inner,
                    req,
                    res,
                )
                for o in shapes
            )
            < 0
        )


def test_candidate_jacobians_match_point_jacobian() -> None:
    arm = PinocchioModel(COLLISION_URDF, FINGERS)
    cand = surface_candidates(arm, COLLISION_URDF, 5, spacing=0.03)
    q = STATES[0][0]
    P, _, J = candidate_jacobians(arm, q, cand)
    for k in (0, len(P) // 2, len(P) - 1):
        np.testing.assert_allclose(
            J[k], arm.point_jacobian(q, "panda_joint5", cand.points[k]), atol=1e-12
        )
        np.testing.assert_allclose(
            P[k], arm.point_position(q, "panda_joint5", cand.points[k]), atol=1e-12
        )
