"""Identities of the Pinocchio model on a 7-joint arm (Franka Panda, fingers locked)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from sensorless.core.pinocchio_model import PinocchioModel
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
