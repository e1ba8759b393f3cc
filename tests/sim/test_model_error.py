"""The plant can differ from the observer's model ([plant.payload], [plant.friction], in the
robot's own schemas): checked against Pinocchio with the payload added, and against the
friction law of :class:`~sensorless.core.pinocchio_model.JointFriction` term by term."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from sensorless.config import ConfigError
from sensorless.core.pinocchio_model import JointFriction, PinocchioModel
from sensorless.core.robot import Payload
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
    plant = _plant(sc, payloads=[Payload("panda_link7", m, tuple(com))])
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
    friction = JointFriction(tuple(b), (0.0,) * 7)
    plant = MujocoPlant(sc.urdf, [], Q, QD, h, locked_joints=sc.robot.locked_joints,
                        friction=[friction])  # fmt: skip
    M, bias = plant.inertia(), plant.bias()
    plant.step(bias, h)  # the bias cancelled: only the damping accelerates the arm
    qdd = (plant.qd - QD) / h
    np.testing.assert_allclose(qdd, np.linalg.solve(M, -b * QD), rtol=1e-3, atol=1e-3)


def test_coulomb_friction_holds_below_and_slips_above(panda) -> None:
    sc, _ = panda
    c = np.full(7, 2.0)  # N·m

    def push(torque: float, friction: np.ndarray | None, joint: int = 6, **law) -> float:
        """A joint's speed after 50 ms of ``torque`` [N·m] on it, gravity cancelled."""
        fr = [JointFriction((0.0,) * 7, tuple(friction), **law)] if friction is not None else []
        plant = MujocoPlant(sc.urdf, [], Q, np.zeros(7), 1e-4,
                            locked_joints=sc.robot.locked_joints, friction=fr)  # fmt: skip
        extra = np.zeros(7)
        extra[joint] = torque
        for _ in range(500):
            plant.step(plant.bias() + extra, 1e-4)
        return float(plant.qd[joint])

    # below the friction level: held (MuJoCo's friction loss is a soft constraint: it
    # creeps, 2.5 % here, it does not slip)
    assert abs(push(1.0, c)) < 0.05 * abs(push(1.0, None))
    # above it: it slips, driven by the torque beyond the friction, τ − c
    slip, free = push(5.0, c), push(3.0, None)
    assert slip == pytest.approx(free, rel=0.1)


def test_the_plant_feels_the_friction_law_itself(panda) -> None:
    """Every term at once, on a moving arm: over one short step the plant accelerates as
    ``M⁻¹ (τ − τ_f(q̇, g(q)))``, the law of JointFriction with Pinocchio's g(q)."""
    sc, model = panda
    fr = JointFriction(viscous=(0.5,) * 7, coulomb=(1.0, 2.0, 1.5, 1.0, 0.5, 0.5, 0.3),
                       offset=(0.2, -0.1, 0.0, 0.1, 0.0, 0.05, 0.0), smooth_velocity=0.05,
                       load=(0.0, 0.05, 0.02, 0.03, 0.0, 0.0, 0.0), scale=(1.2,) * 7,
                       stribeck=(0.5, 1.0, 0.8, 0.4, 0.2, 0.2, 0.1),
                       stribeck_velocity=(0.02, 0.05, 0.1, 0.05, 0.1, 0.2, 0.05))  # fmt: skip
    qd = 0.05 * QD  # inside the smooth sign's band on some joints, past it on others
    h = 1e-7  # the implicit damping's (M + h D)⁻¹ tends to M⁻¹ with h
    plant = MujocoPlant(sc.urdf, [], Q, qd, h, locked_joints=sc.robot.locked_joints,
                        friction=[fr])  # fmt: skip
    M, bias = plant.inertia(), plant.bias()
    tau = bias + np.linspace(-1.0, 1.0, 7)
    plant.step(tau, h)
    qdd = (plant.qd - qd) / h
    law = fr.torque(qd, model.g(Q))
    np.testing.assert_allclose(qdd, np.linalg.solve(M, tau - bias - law), rtol=1e-4, atol=1e-4)


def test_load_friction_grows_with_pinocchios_gravity_torque_and_offset_is_applied(panda) -> None:
    sc, model = panda
    load = (0.0, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0)  # joint 2 only, 0.2 N·m per N·m of load
    g2 = abs(float(model.g(Q)[1]))  # Pinocchio's gravity torque: the reference load [N·m]
    assert g2 > 10.0  # a loaded shoulder
    level = 1.0 + 0.2 * g2  # N·m: F_c + F_l |g|
    c = np.full(7, 1.0)
    below, above = 0.8 * level, 2.0 * level

    def speed(torque: float, friction: bool = True, **law) -> float:
        fr = [JointFriction((0.0,) * 7, tuple(c), smooth_velocity=0.001, **law)] if friction else []
        plant = MujocoPlant(sc.urdf, [], Q, np.zeros(7), 1e-4,
                            locked_joints=sc.robot.locked_joints, friction=fr)  # fmt: skip
        extra = np.zeros(7)
        extra[1] = torque
        for _ in range(500):
            plant.step(plant.bias() + extra, 1e-4)
        return abs(float(plant.qd[1]))

    held = speed(below, load=load)
    assert held < 0.05 * speed(below, friction=False)  # held (the smooth sign's creep)
    assert speed(below) > 5 * held  # without the load term, 0.8 × the level slips
    # above the level it slips, driven by the torque beyond it: as the unloaded friction does
    # under the same excess (the other joints held by their friction alike)
    assert speed(above, load=load) == pytest.approx(speed(above - 0.2 * g2), rel=0.02)
    # the offset τ_0 is a constant torque the drive must supply: the plant feels −τ_0
    offset = tuple(0.5 * (i == 6) for i in range(7))
    plant = MujocoPlant(sc.urdf, [], Q, np.zeros(7), 1e-5, locked_joints=sc.robot.locked_joints,
                        friction=[JointFriction((0.0,) * 7, (0.0,) * 7, offset)])  # fmt: skip
    M = plant.inertia()
    plant.step(plant.bias(), 1e-5)
    qdd = plant.qd / 1e-5
    np.testing.assert_allclose(qdd, np.linalg.solve(M, -np.array(offset)), rtol=1e-3, atol=1e-3)


def test_residual_sees_the_unmodelled_payload_in_free_motion(panda) -> None:
    sc, model = panda
    m, com = 2.0, (0.0, 0.0, 0.2)
    far = tuple(dataclasses.replace(o, center=(5.0, 5.0, 5.0)) for o in sc.obstacles)
    big = dataclasses.replace(sc.detection, thresholds=(1e6,) * 7)
    free = dataclasses.replace(
        sc,
        plant=dataclasses.replace(sc.plant, payload=Payload("panda_link7", m, com)),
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
    one = JointFriction((1.0,), (0.0,))
    with pytest.raises(ConfigError, match=r"plant.friction.viscous must have 7 entries"):
        dataclasses.replace(sc, plant=dataclasses.replace(sc.plant, friction=one))
    with pytest.raises(ValueError, match=r"coulomb and .load must be >= 0"):
        JointFriction((0.0,) * 7, (-1.0,) * 7)
    with pytest.raises(ValueError, match=r"mass must be >= 0"):
        Payload("panda_link7", -1.0, (0.0, 0.0, 0.0))
    paper = load_scenario(ROOT / "scenarios" / "paper_2r.toml")
    with pytest.raises(ConfigError, match=r"kind = 'mujoco'"):
        dataclasses.replace(paper.plant, payload=Payload("link2", 1.0, (0.0, 0.0, 0.0)))
    with pytest.raises(ValueError, match=r"payload link 'nowhere' is not a link"):
        _plant(sc, payloads=[Payload("nowhere", 1.0, (0.0, 0.0, 0.0))])
