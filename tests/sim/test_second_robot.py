"""A second robot: a simulated Panda in MuJoCo whose friction grows with the gravity load
(F_l = 0.08 per N·m, unknown to the model), logged as a real arm's CSV. Thresholds
calibrated on one motion type (about the ready pose) must hold on another (arm reaching
forward, three times the load on joint 2) and find its injected contacts; the constant
per-joint threshold calibrated the same way cannot do both at any margin."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")

from sensorless.core.pinocchio_model import JointFriction
from sensorless.offline.analysis import find_events
from sensorless.offline.calibration import (
    CalibrationSettings,
    calibrate,
    constant_thresholds,
    coverage,
    coverage_warning,
)
from sensorless.offline.labels import Label, score
from sensorless.offline.robot import load_robot
from sensorless.offline.signals import signals
from sensorless.robots import example_robot_data_urdf
from sensorless.sim.joint_logs import Motion, Pulse, simulate_log, write_log

# its module fixtures are expensive runs: one worker runs the whole module (make test: xdist)
pytestmark = pytest.mark.xdist_group("second_robot")

N = 7
LOCKED = {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}
TRUE_FRICTION = JointFriction((0.5,) * N, (1.0,) * N, (0.0,) * N, 0.02, load=(0.08,) * N)
AMPLITUDE = (0.4, 0.3, 0.4, 0.3, 0.5, 0.4, 0.5)
READY = Motion(
    (0, -0.785, 0, -2.356, 0, 1.571, 0.785), AMPLITUDE, (0.11, 0.13, 0.17, 0.19, 0.23, 0.29, 0.31)
)

READY_FAST = Motion(READY.center, AMPLITUDE, tuple(1.3 * f for f in READY.frequency))
REACH = Motion(
    (0.5, 0.2, -0.3, -1.3, 0.3, 1.8, 0.3), AMPLITUDE, (0.07, 0.17, 0.13, 0.23, 0.19, 0.37, 0.29)
)
PULSES = (  # a push on joint 2, one on joint 4, a lighter one on joint 6
    Pulse(4.0, 4.4, (0, 12.0, 0, 0, 0, 0, 0)),
    Pulse(9.0, 9.4, (0, 0, 0, -10.0, 0, 0, 0)),
    Pulse(14.0, 14.4, (0, 0, 0, 0, 0, 4.0, 0)),
)
LABELS = [Label(p.start_s, p.end_s) for p in PULSES]


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("second_robot")
    urdf = example_robot_data_urdf("panda_description/urdf/panda_collision.urdf")
    for name, motion, pulses in (
        ("ready", READY, ()),
        ("ready_fast", READY_FAST, ()),
        ("reach", REACH, PULSES),
    ):
        t, q, qd, tau = simulate_log(urdf, LOCKED, motion, 20.0, TRUE_FRICTION, pulses, 2e-3)
        write_log(tmp / f"{name}.csv", t, q, qd, tau)
    # the robot file a user would write: the friction model without the load dependence
    (tmp / "robot.toml").write_text(
        f'name = "sim_panda"\n[robot]\nurdf = "{urdf}"\n'
        "locked_joints = { panda_finger_joint1 = 0.0, panda_finger_joint2 = 0.0 }\n"
        "[friction]\nviscous = [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5]\n"
        "coulomb = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]\n"
        "offset = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\nsmooth_velocity = 0.02\n"
        "[log]\ncolumns = 22\ntime = 1\nq = [2, 3, 4, 5, 6, 7, 8]\n"
        "qd = [9, 10, 11, 12, 13, 14, 15]\ntorque = [16, 17, 18, 19, 20, 21, 22]\n"
    )
    cfg = load_robot(tmp / "robot.toml")
    model = cfg.build_model()
    runs = [signals(cfg, model, tmp / f"{n}.csv") for n in ("ready", "ready_fast")]
    return cfg, model, runs, signals(cfg, model, tmp / "reach.csv")


def test_the_load_term_recovers_the_unmodelled_friction_slope(logs) -> None:
    cfg, model, runs, _ = logs
    th = calibrate(cfg, model, runs, CalibrationSettings())
    # joints 2–6 carry gravity load; the fitted d is the true F_l = 0.08 within 3 %
    np.testing.assert_allclose(th.d[1:6], 0.08, rtol=0.03)


def test_thresholds_from_one_motion_type_hold_on_another(logs) -> None:
    cfg, model, runs, reach = logs
    th = calibrate(cfg, model, runs, CalibrationSettings())
    events = find_events(reach, th.levels(reach.qd, reach.qdd, reach.load), th.collision_factor)
    s = score(events, LABELS, float(reach.t[-1]), collisions_only=True)
    assert s["detected"] == 3 and s["false_alarms"] == 0, s
    assert s["delay_s"]["max"] < 0.05
    # the log leaves the calibrated region (joint 2's load), and the analysis says so
    w = coverage_warning(reach, coverage(runs))
    assert w is not None and "|g|[2]" in w["message"]


def test_without_the_load_term_or_with_a_constant_it_does_not(logs) -> None:
    cfg, model, runs, reach = logs
    th = calibrate(cfg, model, runs, CalibrationSettings(load_term=False))
    events = find_events(reach, th.levels(reach.qd, reach.qdd, reach.load), th.collision_factor)
    s = score(events, LABELS, float(reach.t[-1]), collisions_only=True)
    assert s["detected"] < 3 or s["false_alarms"] > 0
    for margin in (1.2, 1.5, 1.75, 2.0, 2.5, 3.0, 4.0):  # the constant: misses or false alarms
        events = find_events(reach, constant_thresholds(runs, margin), th.collision_factor)
        s = score(events, LABELS, float(reach.t[-1]), collisions_only=True)
        assert s["detected"] < 3 or s["false_alarms"] > 0, (margin, s)
