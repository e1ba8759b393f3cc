"""`identify` on the simulated second robot, whose truth is known: a Panda in MuJoCo with
rotor inertias, a friction that grows with the gravity load and rises near zero speed
(Stribeck), an offset, drive gains 10 % off the robot file's, and a payload of known mass in
one log. The reference values are the plant's own parameters (`sim/joint_logs.py`), set
here; the fit starts from a robot file that has none of them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sensorless.core.pinocchio_model import JointFriction
from sensorless.core.robot import Payload
from sensorless.offline.identify import identify_logs
from sensorless.offline.robot import load_robot
from sensorless.offline.validation import read_meta
from sensorless.robots import example_robot_data_urdf
from sensorless.sim.joint_logs import Motion, simulate_log

N = 7
LOCKED = {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}
# joints 2, 4 and 6 carry gravity: there the Coulomb level grows with it; joints 1, 3 and 5
# have a Stribeck rise at 0.1 rad/s (on the candidates' grid)
LOAD = (0.0, 0.04, 0.0, 0.05, 0.0, 0.06, 0.0)
STRIBECK = (0.8, 0.0, 0.6, 0.0, 0.4, 0.0, 0.0)
TRUE = JointFriction(
    viscous=(0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3),
    coulomb=(1.2, 1.0, 1.1, 0.9, 0.6, 0.5, 0.4),
    offset=(0.1, -0.2, 0.05, 0.15, -0.05, 0.1, 0.0),
    smooth_velocity=0.02,
    load=LOAD,
    stribeck=STRIBECK,
    stribeck_velocity=(0.1,) * N,
)
ARMATURE = (0.3, 0.3, 0.2, 0.2, 0.1, 0.1, 0.05)  # kg·m²
GAIN = np.array([2.0, 2.0, 1.5, 1.5, 1.0, 1.0, 0.8])  # N·m/A, the plant's drives
ASSUMED = 0.9 * GAIN  # the robot file's: 10 % low
PAYLOAD = Payload(link="panda_link7", mass=3.0, com=(0.06, 0.0, 0.1))  # off joint 7's axis
READY = (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785)
FREQ = (0.11, 0.37, 0.17, 0.19, 0.23, 0.29, 0.31)  # Hz
MOTIONS = {  # exciting motions about three poses, every joint both ways at several speeds
    "a": Motion(READY, (0.9, 0.5, 0.9, 0.5, 1.0, 0.6, 1.0), FREQ),
    "b": Motion((0.4, 0.1, -0.3, -1.6, 0.3, 1.9, 0.0), (0.8, 0.4, 0.8, 0.4, 0.9, 0.5, 0.9),
                (0.13, 0.31, 0.11, 0.23, 0.19, 0.37, 0.29)),
    "c": Motion((-0.4, -0.4, 0.3, -2.0, -0.3, 1.3, 1.2), (0.7, 0.6, 0.7, 0.5, 0.8, 0.6, 0.8),
                (0.17, 0.29, 0.19, 0.13, 0.31, 0.23, 0.37)),
}  # fmt: skip


@pytest.fixture(scope="module")
def identified(tmp_path_factory):
    tmp: Path = tmp_path_factory.mktemp("identify_sim")
    urdf = example_robot_data_urdf("panda_description/urdf/panda_collision.urdf")
    runs = {**{k: (m, ()) for k, m in MOTIONS.items()}, "payload": (MOTIONS["a"], (PAYLOAD,))}
    for name, (motion, payloads) in runs.items():
        t, q, qd, tau = simulate_log(urdf, LOCKED, motion, 24.0, TRUE, (), 2e-3,
                                     armature=ARMATURE, payloads=payloads)  # fmt: skip
        current = tau / GAIN  # what the drives report
        np.savetxt(tmp / f"{name}.csv", np.column_stack([t, q, qd, current]), delimiter=",",
                   fmt="%.12g")  # fmt: skip
    (tmp / "robot.toml").write_text(  # what a user starts from: the URDF and a datasheet
        f'name = "sim_panda"\n[robot]\nurdf = "{urdf}"\n'
        "locked_joints = { panda_finger_joint1 = 0.0, panda_finger_joint2 = 0.0 }\n"
        f"drive_gains = {[float(x) for x in ASSUMED]}\n"
        "[friction]\nviscous = [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5]\n"
        "coulomb = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]\nsmooth_velocity = 0.02\n"
        "[log]\ncolumns = 22\ntime = 1\nq = [2, 3, 4, 5, 6, 7, 8]\n"
        "qd = [9, 10, 11, 12, 13, 14, 15]\ncurrent = [16, 17, 18, 19, 20, 21, 22]\n"
    )
    c = PAYLOAD.com
    (tmp / "meta.csv").write_text(
        "file,day,motion,payload_kg,payload_com_x,payload_com_y,payload_com_z\n"
        + "".join(f"{k}.csv,d1,{k},,,,\n" for k in MOTIONS)
        + f"payload.csv,d1,payload,{PAYLOAD.mass},{c[0]},{c[1]},{c[2]}\n"
    )
    cfg = load_robot(tmp / "robot.toml")
    logs = [str(tmp / f"{k}.csv") for k in (*MOTIONS, "payload")]
    return identify_logs(cfg, logs, [], meta=read_meta(tmp / "meta.csv"))


def test_the_drive_gains_come_from_the_payload_of_known_mass(identified) -> None:
    est, summary, _ = identified
    assert summary["payload"]["gains_kept_from_input"] == []  # the log fixes every gain
    np.testing.assert_allclose(est.gain_scale, GAIN / ASSUMED, rtol=0.05)


def test_each_joint_gets_the_friction_law_it_has(identified) -> None:
    est, summary, _ = identified
    kinds = [law.kind for law in est.laws]
    for j in range(N):
        assert ("load" in kinds[j]) == (LOAD[j] > 0), (j, kinds, summary["friction"])
        assert ("stribeck" in kinds[j]) == (STRIBECK[j] > 0), (j, kinds, summary["friction"])
        if STRIBECK[j] > 0:
            assert est.laws[j].stribeck_velocity == pytest.approx(0.1)


def test_the_parameters_are_recovered_within_5_percent(identified) -> None:
    est, _, _ = identified
    fr = est.friction
    np.testing.assert_allclose(fr.viscous, TRUE.viscous, rtol=0.05)
    np.testing.assert_allclose(fr.coulomb, TRUE.coulomb, rtol=0.05)
    # a rotor's inertia turns with its joint exactly as the link's own inertia about that
    # axis does (the Panda's axes are the joint frames' z): motion fixes their sum, a base
    # parameter, and the URDF's prior only splits it
    urdf_izz = _urdf_izz()
    np.testing.assert_allclose(est.armature + est.standard[:, 9], ARMATURE + urdf_izz, rtol=0.05)
    loaded = np.array(LOAD) > 0
    np.testing.assert_allclose(np.asarray(fr.load)[loaded], np.array(LOAD)[loaded], rtol=0.05)
    rises = np.array(STRIBECK) > 0
    np.testing.assert_allclose(np.asarray(fr.stribeck)[rises], np.array(STRIBECK)[rises], rtol=0.05)
    # an offset shares its column with nothing, but on a loaded joint it trades with the
    # gravity terms: within 0.1 N·m (8 % of the largest Coulomb level; measured 0.06 at most)
    np.testing.assert_allclose(fr.offset, TRUE.offset, atol=0.1)


def _urdf_izz() -> np.ndarray:
    """Each Panda link's inertia about its joint's axis (z), about the joint's origin, from
    Pinocchio's reading of the URDF (the plant's bodies) [kg·m²]."""
    from sensorless.core.pinocchio_model import PinocchioModel

    model = PinocchioModel(
        example_robot_data_urdf("panda_description/urdf/panda_collision.urdf"), LOCKED
    )
    return np.array([model.model.inertias[j].toDynamicParameters()[9] for j in range(1, N + 1)])
