"""Reaction strategies (core/reactions.py) and libfranka's collision behaviour, per sample:
each law is its equation, vanishes into a safe hold as ‖r‖ → 0, stays within the effort
limits; the collision behaviour separates contact from collision per phase."""

from __future__ import annotations

import numpy as np
import pytest

from sensorless.core.control import ComputedTorqueController
from sensorless.core.detection import CollisionBehavior, ConstantLevels
from sensorless.core.monitor import CollisionMonitor, TaskController
from sensorless.core.planar2r import Planar2R
from sensorless.core.reactions import REACTIONS, ReactionSettings, make_reaction
from sensorless.core.trajectory import StraightPath

MODEL = Planar2R()
LIMITS = np.array([2.0, 1.0])


def setup(name: str, settings: ReactionSettings | None = None):
    path = StraightPath(np.zeros(2), np.array([1.0, 0.5]), 0.0, 2.0)
    ct = ComputedTorqueController(MODEL, 100.0, 20.0, path.q_goal)
    reaction = make_reaction(name, MODEL, ct, LIMITS, settings)
    q, qd = np.array([0.4, 0.2]), np.array([0.3, 0.1])
    reaction.start(1.0, q, qd, np.array([0.05, -0.02]), path)
    return reaction, q, qd


def test_torque_reflex_is_gravity_plus_gain_times_residual_minus_damping() -> None:
    reaction, q, qd = setup("torque_reflex", ReactionSettings(reflex_gain=2.0, reflex_damping=0.0))
    r = np.array([0.05, -0.02])
    tau, _ = reaction.torque(1.001, q, qd, r)
    np.testing.assert_allclose(tau, MODEL.g(q) + 2.0 * r, rtol=0, atol=1e-15)
    tau0, _ = reaction.torque(1.002, q, qd, np.zeros(2))  # ‖r‖ → 0: floating
    np.testing.assert_allclose(tau0, MODEL.g(q), rtol=0, atol=1e-15)

    damped, _, _ = setup("torque_reflex", ReactionSettings(reflex_gain=2.0, reflex_damping=5.0))
    tau, _ = damped.torque(1.001, q, qd, r)
    expected = MODEL.g(q) + 2.0 * r - MODEL.M(q) @ (5.0 * qd)
    np.testing.assert_allclose(tau, np.clip(expected, -LIMITS, LIMITS), rtol=0, atol=1e-15)


def test_floating_is_gravity_compensation_with_joint_damping() -> None:
    reaction, q, qd = setup("floating", ReactionSettings(reflex_damping=0.0))
    tau, q_ref = reaction.torque(1.001, q, qd, np.array([0.3, 0.3]))
    np.testing.assert_allclose(tau, MODEL.g(q), rtol=0, atol=1e-15)
    assert np.all(np.isnan(q_ref))
    damped, _, _ = setup("floating", ReactionSettings(reflex_damping=5.0))
    tau, _ = damped.torque(1.001, q, qd, np.zeros(2))
    np.testing.assert_allclose(tau, MODEL.g(q) - MODEL.M(q) @ (5.0 * qd), rtol=0, atol=1e-15)


def test_admittance_moves_the_reference_along_the_residual_and_holds_without_one() -> None:
    reaction, q, qd = setup("admittance", ReactionSettings(admittance_gain=0.5))
    r = np.array([0.2, -0.1])
    _, q_ref = reaction.torque(1.010, q, qd, r)  # 10 ms at q̇_d = K_R r
    np.testing.assert_allclose(q_ref, q + 0.5 * r * 0.010, rtol=0, atol=1e-15)
    _, again = reaction.torque(1.020, q, qd, np.zeros(2))
    np.testing.assert_array_equal(again, q_ref)  # no residual: the reference holds


def test_stops_end_at_rest_where_the_path_deceleration_puts_them() -> None:
    """Latched at t = 1 s of a 2 s quintic: s_b = 0.5, ṡ_b = 15/16 1/s (the quintic's
    derivative by hand); a constant deceleration over 0.1 s rests at s_b + ṡ_b 0.1 / 2, and
    the reversal retraces ṡ_b · 0.3 s of path from there."""
    dq = np.array([1.0, 0.5])
    s_b, sd_b = 0.5, 30.0 * 0.25 * 0.25 / 2.0
    rest = s_b + sd_b * 0.1 / 2.0
    for name in ("stop1", "stop2"):
        reaction, q, qd = setup(name)
        _, q_ref = reaction.torque(5.0, q, qd, np.zeros(2))
        np.testing.assert_allclose(q_ref, rest * dq, rtol=0, atol=1e-15)
    reversal, q, qd = setup("reversal", ReactionSettings(stop_time=0.1, reverse_time=0.3))
    _, at_rest = reversal.torque(1.1, q, qd, np.zeros(2))  # the stop's end: s = rest
    np.testing.assert_allclose(at_rest, rest * dq, rtol=0, atol=1e-15)
    _, back = reversal.torque(5.0, q, qd, np.zeros(2))
    np.testing.assert_allclose(back, (rest - sd_b * 0.3) * dq, rtol=0, atol=1e-15)
    stop0, q, qd = setup("stop0")
    _, q_ref = stop0.torque(1.5, q * 2, qd, np.zeros(2))
    np.testing.assert_array_equal(q_ref, q)


def test_reversal_on_a_path_that_goes_nowhere_holds_finite() -> None:
    path = StraightPath(np.full(2, 0.3), np.full(2, 0.3), 0.0, 2.0)
    ct = ComputedTorqueController(MODEL, 100.0, 20.0, path.q_goal)
    reaction = make_reaction("reversal", MODEL, ct, LIMITS)
    q = np.full(2, 0.3)
    reaction.start(1.0, q, np.zeros(2), np.zeros(2), path)
    for t in (1.05, 1.3, 3.0):
        tau, q_ref = reaction.torque(t, q, np.zeros(2), np.zeros(2))
        assert np.all(np.isfinite(tau))
        np.testing.assert_array_equal(q_ref, q)


@pytest.mark.parametrize("name", REACTIONS)
def test_every_reaction_stays_within_the_effort_limits(name: str) -> None:
    rng = np.random.default_rng(0)
    reaction, q, _ = setup(name, ReactionSettings(reflex_gain=50.0, admittance_gain=5.0))
    for k in range(200):
        q_k, qd_k = q + rng.normal(0, 0.5, 2), rng.normal(0, 3.0, 2)
        tau, _ = reaction.torque(1.0 + 1e-3 * (k + 1), q_k, qd_k, rng.normal(0, 5.0, 2))
        assert np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= LIMITS)


def test_task_controller_runs_the_reaction_from_the_latch() -> None:
    path = StraightPath(np.zeros(2), np.array([1.0, 0.5]), 0.0, 2.0)
    ct = ComputedTorqueController(MODEL, 100.0, 20.0, path.q_goal)
    ctl = TaskController(MODEL, ct, path, 1e-3, "floating", limits=LIMITS)
    q, qd = np.array([0.4, 0.2]), np.zeros(2)
    from sensorless.core.supervisor import Phase

    before = ctl.update(0.5, q, qd, np.zeros(2), Phase.FREE).tau
    assert not np.allclose(before, MODEL.g(q))  # tracking the path
    ctl.collided(0.5)
    after = ctl.update(0.501, q, qd, np.zeros(2), Phase.COLLISION).tau
    np.testing.assert_allclose(after, MODEL.g(q), rtol=0, atol=1e-15)
    with pytest.raises(ValueError, match=r"on_collision must be one of"):
        TaskController(MODEL, ct, path, 1e-3, "retreat")
    with pytest.raises(ValueError, match=r"on_collision must be one of"):
        TaskController(MODEL, ct, path, 1e-3, "hybrid")  # a phase now, not a reaction


def test_collision_behaviour_refuses_lower_above_upper_by_name() -> None:
    with pytest.raises(ValueError, match=r"lower_nominal\[1\] = 3.0 N·m exceeds upper_nominal"):
        CollisionBehavior(1.0, 2.0, [1.0, 3.0], [2.0, 2.0], n=2)
    with pytest.raises(ValueError, match=r"lower_acceleration\[0\]"):
        CollisionBehavior(5.0, 2.0, 1.0, 2.0, n=2)
    with pytest.raises(ValueError, match=r"acceleration_threshold must be finite and > 0"):
        CollisionBehavior(1.0, 2.0, 1.0, 2.0, n=2, acceleration_threshold=0.0)


def test_collision_behaviour_levels_per_phase_and_contact_versus_collision() -> None:
    det = CollisionBehavior([2.0, 2.0], [4.0, 4.0], [0.5, 0.5], [1.0, 1.0], n=2,
                            acceleration_threshold=1.0, phase_delay=1)  # fmt: skip
    np.testing.assert_array_equal(det.level(0.0, np.zeros(2)), [0.5, 0.5])
    # 10 rad/s² at 0.01 s: the phase one sample later is the acceleration one
    np.testing.assert_array_equal(det.level(0.01, np.array([0.1, 0.0])), [0.5, 0.5])
    np.testing.assert_array_equal(det.level(0.02, np.array([0.1, 0.0])), [2.0, 2.0])
    np.testing.assert_array_equal(det.collision_level(np.zeros(2)), [4.0, 4.0])
    np.testing.assert_array_equal(det.level(0.03, np.array([0.1, 0.0])), [0.5, 0.5])  # steady
    # in a monitor: between lower and upper is contact only; above upper latches
    mon = CollisionMonitor(MODEL, 50.0, det, 1e-3)
    q = np.array([0.3, 0.2])
    push = np.array([0.0, 0.7])  # steady: r → 0.7 N·m, above 0.5 (contact), below 1.0
    rec = None
    for k in range(400):
        rec = mon.step(k * 1e-3, q, np.zeros(2), MODEL.g(q) - push)
    assert rec is not None and rec.contact[1] and not rec.collision
    for k in range(400, 800):
        rec = mon.step(k * 1e-3, q, np.zeros(2), MODEL.g(q) - 2 * push)  # 1.4 N·m > 1.0
    assert rec.collision and rec.link == 2
    mon.recover(0.8, "operator")
    assert not mon.collision
    ConstantLevels(0.1, 2)  # the other detectors have no collision_level: factor · θ
