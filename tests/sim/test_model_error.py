"""The plant can differ from the observer's model ([plant] payload_mass, payload_com,
viscous_friction, coulomb_friction): checked against Pinocchio with the payload added, and
against the friction laws the keys name."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from sensorless.config import ConfigError
from sensorless.core.pinocchio_model import PinocchioModel
from sensorless.sim.mujoco_plant import MujocoPlant
from sensorless.sim.runner import build_model, run
from sensorless.sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
PANDA = ROOT / "scenarios" / "panda" / "panda_link7.toml"
Q = np.array([0.3, -0.5, 0.2, -2.0, 0.4, 1.8, 0.9])  # rad
QD = np.array([0.4, -0.3, 0.5, 0.2, -0.6, 0.3, 0.8])  # rad/s


@pytest.fixture(scope="module")
def panda():
    sc = load_scenario(PANDA)
    return sc, build_model(sc)


def _plant(sc, **kw) -> MujocoPlant:
    return MujocoPlant(sc.urdf, [], Q, QD, 1e-4, locked_joints=sc.robot.locked_joints, **kw)


def test_payload_is_pinocchio_with_the_point_mass_added(panda) -> None:
    sc, _ = panda
    m, com = 1.5, np.array([0.02, -0.01, 0.15])  # kg; m, in link 7's frame
    plant = _plant(sc, payload_mass=m, payload_com=com)
    ref = PinocchioModel(sc.urdf, sc.robot.locked_joints, gravity=sc.robot.gravity)
    j = ref.model.njoints - 1  # the last joint
    ref.model.inertias[j] = ref.model.inertias[j] + pin.Inertia(
        m, com, np.eye(3) * 0.4 * m * 0.01**2
    )
    ref.data = ref.model.createData()
    M = pin.crba(ref.model, ref.data, Q)
    M = np.triu(M) + np.triu(M, 1).T
    np.testing.assert_allclose(plant.inertia(), M, rtol=1e-9, atol=1e-10)
    bias = pin.rnea(ref.model, ref.data, Q, QD, np.zeros(7))
    np.testing.assert_allclose(plant.bias(), bias, rtol=1e-9, atol=1e-9)
    # and the observer's own model does not know it: g differs by J_comᵀ m g
    nominal = _plant(sc)
    assert np.abs(plant.bias() - nominal.bias()).max() > 1.0  # N·m


def test_viscous_friction_decelerates_as_minus_b_qd(panda) -> None:
    sc, _ = panda
    b = np.array([2.0, 1.5, 1.0, 1.0, 0.5, 0.5, 0.2])  # N·m·s/rad
    h = 1e-5
    plant = MujocoPlant(sc.urdf, [], Q, QD, h, locked_joints=sc.robot.locked_joints, damping=b)
    M, bias = plant.inertia(), plant.bias()
    plant.step(bias, h)  # the bias cancelled: only the damping accelerates the arm
    qdd = (plant.qd - QD) / h
    np.testing.assert_allclose(qdd, np.linalg.solve(M, -b * QD), rtol=1e-3, atol=1e-3)


def test_coulomb_friction_holds_below_and_slips_above(panda) -> None:
    sc, _ = panda
    c = np.full(7, 2.0)  # N·m

    def push(torque: float, friction: np.ndarray | None) -> float:
        """Joint 7's speed after 50 ms of ``torque`` [N·m] on it, gravity cancelled."""
        kw = {"frictionloss": friction} if friction is not None else {}
        plant = MujocoPlant(sc.urdf, [], Q, np.zeros(7), 1e-4,
                            locked_joints=sc.robot.locked_joints, **kw)  # fmt: skip
        extra = np.zeros(7)
        extra[6] = torque
        for _ in range(500):
            plant.step(plant.bias() + extra, 1e-4)
        return float(plant.qd[6])

    # below the friction level: held (MuJoCo's friction loss is a soft constraint: it
    # creeps, 2.5 % here, it does not slip)
    assert abs(push(1.0, c)) < 0.05 * abs(push(1.0, None))
    # above it: it slips, driven by the torque beyond the friction, τ − c
    slip, free = push(5.0, c), push(3.0, None)
    assert slip == pytest.approx(free, rel=0.1)


def test_residual_sees_the_unmodelled_payload_in_free_motion(panda) -> None:
    sc, model = panda
    m, com = 2.0, (0.0, 0.0, 0.2)
    far = tuple(dataclasses.replace(o, center=(5.0, 5.0, 5.0)) for o in sc.obstacles)
    big = dataclasses.replace(sc.detection, thresholds=(1e6,) * 7)
    free = dataclasses.replace(
        sc,
        plant=dataclasses.replace(sc.plant, payload_mass=m, payload_com=com),
        obstacles=far,
        detection=big,
        simulation=dataclasses.replace(sc.simulation, duration=1.0),
        motion=dataclasses.replace(sc.motion, t_start=0.9),
    )
    L = run(free).log
    # held at q0 before the move (t < t_start), the arm sags onto its computed-torque spring
    # (ω = 20 rad/s) and r settles on the payload's gravity torque
    k = int(np.searchsorted(L.t, 0.85))
    assert np.abs(L.qd[k]).max() < 1e-3
    ref = PinocchioModel(sc.urdf, sc.robot.locked_joints, gravity=sc.robot.gravity)
    j = ref.model.njoints - 1
    ref.model.inertias[j] = ref.model.inertias[j] + pin.Inertia(m, np.array(com), np.eye(3) * 1e-4)
    ref.data = ref.model.createData()
    extra = pin.computeGeneralizedGravity(ref.model, ref.data, L.q[k]) - model.g(L.q[k])
    # τ_ext = −(extra gravity): the residual estimates the torque the model does not explain
    np.testing.assert_allclose(L.r[k], -extra, atol=0.005 * np.abs(extra).max())


def test_model_error_keys_are_checked() -> None:
    sc = load_scenario(PANDA)
    with pytest.raises(ConfigError, match=r"plant.viscous_friction must have 7 entries"):
        dataclasses.replace(sc, plant=dataclasses.replace(sc.plant, viscous_friction=(1.0,)))
    with pytest.raises(ConfigError, match=r"plant.coulomb_friction must be >= 0"):
        dataclasses.replace(sc.plant, coulomb_friction=(-1.0,) * 7)
    with pytest.raises(ConfigError, match=r"plant.payload_mass must be >= 0"):
        dataclasses.replace(sc.plant, payload_mass=-1.0)
    paper = load_scenario(ROOT / "scenarios" / "paper_2r.toml")
    with pytest.raises(ConfigError, match=r"kind = 'mujoco'"):
        dataclasses.replace(paper.plant, payload_mass=1.0)
