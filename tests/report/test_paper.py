"""The contact curve, the excursion's geometric limit and the gain criterion of the paper
scenario, against the plant's contact model and closed forms derived by hand."""

from __future__ import annotations

import dataclasses
import math
import sys

import numpy as np
import pytest
from scipy.optimize import brentq

from sensorless.core.control import tangent_basis
from sensorless.core.planar2r import Planar2R
from sensorless.report.paper import (
    PAPER,
    contact_curve,
    excursion_bounds,
    free_motion_onset_s,
    straight_arm_contact_q1,
)
from sensorless.report.summary import summarize
from sensorless.sim.contact import contact_state
from sensorless.sim.runner import build_model, run
from sensorless.sim.scenario import Scenario

from conftest import ROOT

# a configuration beside the contact curve: the computed-torque rest in contact of the
# scenario's gains (static equilibrium M Kp (q_d − q) + τ_c(q) = 0, solved with scipy)
REST = np.radians([95.98, -60.80])


def test_curve_is_link2_tangency_at_f_d(model: Planar2R, paper: Scenario) -> None:
    circle = paper.obstacles[0]
    curve = contact_curve(model, circle, 0.1, REST)
    assert curve.S[0] == 0.0 and np.all(np.diff(curve.S) > 0)
    for k in np.linspace(0, len(curve.S) - 1, 25).astype(int):
        q = curve.q[k]
        st = contact_state(model, paper.obstacles, q, np.zeros(2))  # the plant's contact
        assert st.link == 2 and st.n_contacts == 1
        assert st.d == pytest.approx(curve.d[k], abs=1e-6)
        assert np.linalg.norm(st.tau_c) == pytest.approx(0.1, rel=1e-4)  # rests at f_d
        assert st.angle == pytest.approx(curve.theta[k] - 2 * math.pi * round(
            (curve.theta[k] - st.angle) / (2 * math.pi)), abs=1e-6)  # fmt: skip
        # the curve runs along +T of eq. (12) (orthogonality: the rigid circle, below)
        if 0 < k < len(curve.S) - 1:
            dq = curve.q[k + 1] - curve.q[k - 1]
            T = tangent_basis(st.tau_c / np.linalg.norm(st.tau_c))[:, 0]
            assert T @ dq > 0


def test_angle_rate_along_the_curve_is_the_closed_form(model: Planar2R, paper: Scenario) -> None:
    # dθ/dS = −ϱ/√(1 + (1 + ϱ)²), ϱ = l1 cos q2 / d (derived by differentiating the tangency
    # at a fixed radius: a stiff circle, no penetration)
    rigid = dataclasses.replace(paper.obstacles[0], stiffness=1e9)
    curve = contact_curve(model, rigid, 0.1, REST)
    l1, _ = model.link_lengths
    rate = np.gradient(curve.theta, curve.S)
    rho = l1 * np.cos(curve.q[:, 1]) / curve.d
    closed = -rho / np.sqrt(1 + (1 + rho) ** 2)
    inner = slice(5, -5)
    np.testing.assert_allclose(rate[inner], closed[inner], atol=1e-4)
    # its tangent is orthogonal to τ_c (virtual work): it is T of eq. (12)
    for k in np.linspace(5, len(curve.S) - 6, 25).astype(int):
        tau_c = contact_state(model, (rigid,), curve.q[k], np.zeros(2)).tau_c
        dq = curve.q[k + 1] - curve.q[k - 1]
        assert abs(tau_c @ dq) / (np.linalg.norm(tau_c) * np.linalg.norm(dq)) < 1e-4
    # the fold: where q2 crosses −π/2 the contact angle stops changing
    k = int(np.argmin(np.abs(curve.q[:, 1] + math.pi / 2)))
    assert abs(rate[k]) < 5e-3


def test_limit_is_the_largest_stroke_and_bounds_shorter_ones(
    model: Planar2R, paper: Scenario
) -> None:
    curve = contact_curve(model, paper.obstacles[0], 0.1, REST)
    L = 2 * 0.2 / (0.2 * math.pi)  # 2A/ω of s_d = 0.2 sin 0.2πt
    limit = curve.limit_deg(L)
    peak = math.degrees(np.max(np.abs(np.gradient(curve.theta, curve.S))))
    assert limit <= peak * L * (1 + 1e-6)  # never more than the steepest rate over a stroke
    assert 0.9 * peak * L < limit  # the rate is nearly flat near its peak
    assert curve.limit_deg(L / 2) < limit
    S_sw = curve.locate(REST)
    assert curve.limit_deg(L, through=S_sw) <= limit
    assert curve.range_deg(S_sw, S_sw + 10.0) is None  # leaves the branch: no prediction
    with pytest.raises(ValueError, match="length"):
        curve.limit_deg(0.0)
    with pytest.raises(ValueError, match="tangency"):
        contact_curve(model, paper.obstacles[0], 0.1, np.array([0.0, 0.0]))


def test_the_stroke_follows_the_clock_of_s_d(model: Planar2R, paper: Scenario) -> None:
    circle = paper.obstacles[0]
    run_clock = paper.hybrid
    switch_clock = dataclasses.replace(paper.hybrid, s_clock="switch")
    assert run_clock.s_clock == "run"  # the paper's s_d(t), the default
    lo, hi = run_clock.s_stroke(4.12)
    assert hi - lo == pytest.approx(2 / math.pi)
    assert lo == pytest.approx((math.cos(0.2 * math.pi * 4.12) - 1) / math.pi)
    assert switch_clock.s_stroke(4.12) == pytest.approx((0.0, 2 / math.pi))
    a = excursion_bounds(model, circle, run_clock, REST, 4.12)
    b = excursion_bounds(model, circle, switch_clock, REST, 4.12)
    # from the rest, +T runs toward the fold: the switch-timed first stroke moves little
    assert b.expected < 0.6 * a.expected
    assert a.expected <= a.limit and b.expected <= b.limit


def test_stretched_arm_touches_at_sixty_degrees(model: Planar2R, paper: Scenario) -> None:
    # tangent from joint 1 to the circle of centre (0.4, 0), ρ = 0.2: 30° below +x, q1 = 60°
    assert straight_arm_contact_q1(model, paper.obstacles[0]) == pytest.approx(math.pi / 3)


def test_onset_without_filter_is_the_critically_damped_closed_form() -> None:
    # e(t) = e0 (1 + ωt) e^{−ωt}: q1 = π/3 of π/2 when (1 + x) e^{−x} = 1/3, x = ωt
    x = brentq(lambda x: (1 + x) * math.exp(-x) - 1 / 3, 1.0, 4.0)
    t = free_motion_onset_s(3.0, math.pi / 3, math.pi / 2, 0.0)
    assert t == pytest.approx(x / 3.0, rel=1e-7)
    assert free_motion_onset_s(3.0, math.pi / 3, math.pi / 2, 0.02) < t  # filter: less damping


def test_joint_1_gains_solve_their_criterion_joint_2_are_the_grid_result(
    paper: Scenario,
) -> None:
    """Joint 1 is re-solved here; joint 2's grid (12 min) is not re-run: its result is."""
    sys.path.insert(0, str(ROOT / "scenarios"))
    try:
        from paper_2r_gains import omega_1
    finally:
        sys.path.pop(0)
    w1 = omega_1(paper)
    Kp, Kd = paper.free_motion.Kp, paper.free_motion.Kd
    assert Kp[0] == pytest.approx(w1 * w1, rel=1e-4)
    assert Kd[0] == pytest.approx(2 * w1, rel=1e-4)  # ζ1 = 1
    assert (math.sqrt(Kp[1]), Kd[1] / (2 * math.sqrt(Kp[1]))) == pytest.approx((6.0, 0.35))


def test_switch_timed_run_moves_as_its_geometry_predicts(paper: Scenario) -> None:
    """The choice of clock, in the plant: switch-timed s_d first runs toward the fold."""
    sc = dataclasses.replace(paper, hybrid=dataclasses.replace(paper.hybrid, s_clock="switch"))
    s = summarize(sc, run(sc), build_model(sc))
    assert s["contact_angle_excursion_deg"] < 8.0  # the observation (4.3° before)
    assert (
        0.0 <= s["contact_angle_excursion_deg"] - s["contact_angle_excursion_expected_deg"] <= 2.0
    )
    assert s["contact_angle_excursion_deg"] <= s["contact_angle_excursion_limit_deg"]
    assert PAPER["contact_angle_excursion_deg"] > s["contact_angle_excursion_limit_deg"]
