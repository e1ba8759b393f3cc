"""MuJoCo as an independent plant: model agreement, residual bounds, contact-only truth."""

from __future__ import annotations

import numpy as np
import pytest

from sensorless.core.control import ComputedTorqueController
from sensorless.core.observer import MomentumObserver
from sensorless.core.pinocchio_model import PinocchioModel
from sensorless.robots import PLANAR_2R_URDF
from sensorless.sim.mujoco_plant import MujocoPlant
from sensorless.sim.obstacles import BoxObstacle, SphereObstacle

PAPER_SPHERE = SphereObstacle(center=(0.4, 0.0, 0.0), radius=0.2, stiffness=50.0)


@pytest.fixture(scope="module")
def pmodel() -> PinocchioModel:
    return PinocchioModel(PLANAR_2R_URDF)


def test_mujoco_inertia_and_bias_match_pinocchio(pmodel: PinocchioModel) -> None:
    rng = np.random.default_rng(5)
    for _ in range(5):
        q, qd = rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2)
        plant = MujocoPlant(PLANAR_2R_URDF, [], q, qd)
        np.testing.assert_allclose(plant.inertia(), pmodel.M(q), rtol=1e-12, atol=1e-15)
        expected = pmodel.C(q, qd) @ qd + pmodel.g(q)
        np.testing.assert_allclose(plant.bias(), expected, rtol=1e-12, atol=1e-14)


def _paper_motion(pmodel, timestep: float, seconds: float = 4.0):
    """CT regulation into the paper's obstacle (as a sphere), exact states, 1 kHz observer."""
    plant = MujocoPlant(PLANAR_2R_URDF, [PAPER_SPHERE], np.zeros(2), np.zeros(2), timestep)
    ct = ComputedTorqueController(pmodel, [9.0, 64.0], [6.0, 5.0], [np.pi / 2, 0.0])
    K, Ts = 50.0, 1e-3
    obs = MomentumObserver(pmodel, K)
    obs.reset(0.0, plant.q, plant.qd)
    phi = np.exp(-K * Ts)
    r_ref = np.zeros(2)
    rows = []
    for _ in range(round(seconds / Ts)):
        tau = ct.update(plant.q, plant.qd)
        plant.step(tau, Ts)
        r_ref = phi * r_ref + (1 - phi) * plant.tau_c_last_step  # eq. (7) of the truth
        r = obs.update(plant.t, plant.q, plant.qd, tau)
        rows.append((plant.t, *r, *r_ref, *plant.tau_c_last_step))
    return np.array(rows)


def test_free_motion_residual_is_first_order_in_the_step(pmodel) -> None:
    # Semi-implicit Euler: per step, Δp differs from h(τ − α) by O(h²), so the residual's
    # free-motion error is O(h): it must shrink ~10× from h = 1 ms to 0.1 ms.
    errs = []
    for h in (1e-3, 1e-4):
        L = _paper_motion(pmodel, h, seconds=0.7)  # the arm reaches the sphere at ~0.75 s
        assert np.all(L[:, 5:7] == 0.0)
        errs.append(np.abs(L[:, 1:3]).max())
    assert errs[0] / errs[1] == pytest.approx(10.0, rel=0.2)
    assert errs[1] < 1e-4


def test_residual_is_filtered_contact_torque_in_contact(pmodel) -> None:
    L = _paper_motion(pmodel, 1e-4)
    contact = np.any(L[:, 5:7] != 0.0, axis=1)
    assert contact.sum() > 1000 and np.abs(L[:, 5:7]).max() > 0.05
    assert np.abs(L[:, 1:3] - L[:, 3:5]).max() <= 0.02  # the bound; measured ~1e-5
    assert np.abs(L[:, 1:3] - L[:, 3:5]).max() <= 1e-4


def test_joint_limit_forces_are_not_contacts() -> None:
    # URDF limits kept and the arm driven past them: qfrc_constraint is non-zero, τ_c is zero
    plant = MujocoPlant(PLANAR_2R_URDF, [], np.array([6.35, 0.0]), np.zeros(2), joint_limits=True)
    plant.step(np.array([0.5, 0.0]), 1e-3)
    assert np.abs(plant.data.qfrc_constraint).max() > 1e-3
    np.testing.assert_array_equal(plant.tau_c_last_step, 0.0)


def test_box_obstacle_contact_and_bad_input() -> None:
    box = BoxObstacle(center=(0.35, 0.0, -0.1), half_size=(0.05, 0.05, 0.1), stiffness=100.0)
    plant = MujocoPlant(PLANAR_2R_URDF, [box], np.array([np.pi / 2, 0.0]), np.zeros(2))
    plant.step(np.zeros(2), 1e-3)
    assert plant.tau_c_last_step[1] != 0.0  # link 2 rests on the box
    with pytest.raises(ValueError, match="sphere radius must be > 0"):
        SphereObstacle(center=(0, 0, 0), radius=0.0, stiffness=1.0)
    with pytest.raises(ValueError, match="whole number of plant steps"):
        plant.step(np.zeros(2), 1e-3 + 1e-5)
