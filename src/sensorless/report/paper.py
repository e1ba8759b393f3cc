"""The paper's Section V against this reproduction: the instants and numbers the paper states,
and how far the hybrid task *can* move the contact along the obstacle.

Contact curve
-------------
With link 2 of the planar 2R tangent to a circle of centre ``c`` and radius ``ρ`` (an
"internal" contact, the paper's Sect. III), the configurations in contact form a curve in
joint space. With ``E`` the elbow, ``D = |c − E|`` and ``φ = q1 + q2`` the angle of link 2, the
tangency ``(c − E)·y₂(φ) = ρ_e`` gives ``φ = β + arccos(ρ_e / D)`` (``β`` the direction of
``c − E``), the contact at ``d = √(D² − ρ_e²)`` along link 2, and the contact angle (polar
angle of the contact point about ``c``) ``θ = φ − π``. ``ρ_e = ρ − δ`` is the radius the link
rests at when ``‖τ_c‖ = f_d``: the normal force is ``F_n = f_d / ‖(d + l1 cos q2, d)‖``
(``τ_c = −F_n (d + l1 cos q2, d)``) and ``δ = F_n / K_c``.

Differentiating the tangency, ``(d + l1 cos q2) dφ = l1 cos q2 dq2``, so along the curve
``dq2 = −(1 + ϱ) dq1`` and ``dθ = −ϱ dq1`` with ``ϱ = l1 cos q2 / d``. The curve's tangent is
orthogonal to ``τ_c`` (a motion along the surface does no work), so it is ``T`` of eq. (12)
and ``s = Tᵀq̇`` is the rate of the joint-space arc length ``S`` (on the curve):
``|dθ/dS| = |ϱ| / √(1 + (1 + ϱ)²)``, zero at the fold ``q2 = ±π/2``.

With the integral action of eq. (17) on ``s``, ``∫(s_d − s) dt → 0``: after the switch the arm
moves along the curve by ``S − S_sw = ∫_{t_sw}^t s_d``, whose range over a period is
:meth:`~sensorless.core.control.HybridTask.s_stroke` (``2A/ω`` long). The excursion of ``θ``
is therefore, for exact tracking on the curve, at most the largest range of ``θ`` over any
stretch of the curve of that length
(:meth:`ContactCurve.limit_deg`; ``through=`` restricts it to stretches through a point), and
expected to be the range over the stretch the phase of ``s_d`` at the switch picks
(:meth:`ContactCurve.range_deg`). Units: m, rad, N·m; angles
returned in degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from sensorless.core.control import HybridTask, tangent_basis
from sensorless.core.model import FloatArray, RobotModel
from sensorless.core.planar2r import Planar2R
from sensorless.sim.obstacles import CircleObstacle
from sensorless.sim.runner import RunLog
from sensorless.sim.scenario import Scenario

# What Sect. V states (the figures' captions and text), in SI units.
PAPER = {
    "detection_s": 0.795,  # t_c, "collision is detected"
    "switch_s": 4.133,  # t_sw, switch to the hybrid law
    "contact_angle_excursion_deg": 19.0,  # "about 2πρ·(19/360) m on the contour"
    "normal_force_peak_to_peak_rel": 0.4,  # "less than 40 % of the average value"
}

GRID = 20001  # samples of q1 over one turn (0.018° apart)
WINDOW = 2000  # samples of θ over one stroke
NEAR = 0.1  # rad: how far from the curve (in q2, at its q1) a reference configuration may lie


@dataclass(frozen=True)
class ContactCurve:
    """One branch of the contact curve, ordered by arc length along ``+T``.

    Attributes
    ----------
    q : (N, 2) ndarray — configurations in contact [rad]
    S : (N,) ndarray — joint-space arc length [rad], increasing along ``+T`` of
        :func:`~sensorless.core.control.tangent_basis` (the sign of ``s``)
    theta : (N,) ndarray — contact angle about the obstacle's centre [rad], unwrapped
    d : (N,) ndarray — contact distance along link 2 [m], in ``(0, l2]``
    """

    q: FloatArray
    S: FloatArray
    theta: FloatArray
    d: FloatArray

    def locate(self, q: FloatArray) -> float:
        """Arc length ``S`` [rad] of the curve point nearest (joint space) to ``q`` (2,) [rad]."""
        dq = np.angle(np.exp(1j * (self.q - np.asarray(q, dtype=float))))  # wrapped to ±π
        return float(self.S[int(np.argmin(np.einsum("ij,ij->i", dq, dq)))])

    def range_deg(self, lo: float, hi: float) -> float | None:
        """Range of ``θ`` [deg] over ``S ∈ [lo, hi]`` [rad]; None when the stretch leaves the
        branch (the contact changes kind there, e.g. to the tip: no prediction)."""
        if lo < self.S[0] or hi > self.S[-1]:
            return None
        th = np.interp(np.linspace(lo, hi, WINDOW + 1), self.S, self.theta)
        return math.degrees(float(np.ptp(th)))

    def limit_deg(self, length: float, through: float | None = None) -> float | None:
        """Largest range of ``θ`` [deg] over a stretch of the curve ``length`` [rad] long
        (that contains ``S = through`` when given); None when the branch is shorter. Every
        stretch starting on a grid of ``length / WINDOW`` is tried."""
        if not length > 0.0:
            raise ValueError(f"length must be > 0 rad, got {length!r}")
        s = np.arange(self.S[0], self.S[-1], length / WINDOW)
        if s.size <= WINDOW:
            return None
        th = sliding_window_view(np.interp(s, self.S, self.theta), WINDOW + 1)
        ranges = th.max(axis=1) - th.min(axis=1)
        if through is not None:
            starts = s[: ranges.size]
            ranges = ranges[(starts <= through) & (through <= starts + length)]
            if ranges.size == 0:
                return None
        return math.degrees(float(ranges.max()))


def contact_curve(
    model: Planar2R, circle: CircleObstacle, f_d: float, q_ref: FloatArray
) -> ContactCurve:
    """The branch of link-2 tangency to ``circle`` through (the side of) ``q_ref`` (2,) [rad].

    ``f_d`` [N·m] sets the penetration ``δ = F_n / K_c`` the link rests at (module notes).
    Raises ``ValueError`` when ``q_ref`` is not within ``NEAR`` of a link-2 tangency.
    """
    l1, l2 = model.link_lengths
    c = np.asarray(circle.center, dtype=float)
    q1 = np.linspace(-math.pi, math.pi, GRID)
    E = l1 * np.column_stack([np.sin(q1), -np.cos(q1)])
    w = c - E
    D = np.hypot(w[:, 0], w[:, 1])
    beta = np.arctan2(w[:, 1], w[:, 0])
    rho = np.full_like(q1, circle.radius)
    for _ in range(8):  # fixed point on the penetration (δ/ρ ≈ 2 %: 1e-9 after 8 passes)
        with np.errstate(invalid="ignore"):
            phi = np.unwrap(beta) + np.arccos(rho / D)  # continuous in q1 (β may wrap)
            d = np.sqrt(D**2 - rho**2)
        q2 = phi - q1
        F_n = f_d / np.hypot(d + l1 * np.cos(q2), d)
        rho = circle.radius - F_n / circle.stiffness
    # link 1 clear of the circle: distance from c to the segment O–E
    u = np.clip(E @ c / l1**2, 0.0, 1.0)
    link1 = np.hypot(*(c - u[:, None] * E).T)
    ok = np.isfinite(d) & (d > 0.0) & (d <= l2) & (link1 > circle.radius)
    i_ref = int(np.argmin(np.abs(np.angle(np.exp(1j * (q1 - q_ref[0]))))))
    if not ok[i_ref] or abs(np.angle(np.exp(1j * (q2[i_ref] - q_ref[1])))) > NEAR:
        raise ValueError(
            f"q_ref = {np.round(q_ref, 4).tolist()} rad is not beside a link-2 tangency to the"
            f" circle at {c.tolist()} m"
        )
    lo = hi = i_ref
    while lo > 0 and ok[lo - 1]:
        lo -= 1
    while hi < GRID - 1 and ok[hi + 1]:
        hi += 1
    q = np.column_stack([q1, q2])[lo : hi + 1]
    dS = np.hypot(np.diff(q[:, 0]), np.diff(q[:, 1]))
    S = np.concatenate([[0.0], np.cumsum(dS)])
    theta = np.unwrap(phi[lo : hi + 1] - math.pi)
    # orient S along +T: the sign of s of the hybrid law at the reference point
    k = int(np.clip(i_ref - lo, 1, len(S) - 2))
    tau_c = -np.array([d[lo + k] + l1 * math.cos(q[k, 1]), d[lo + k]])
    T = tangent_basis(tau_c / np.linalg.norm(tau_c))[:, 0]
    d = d[lo : hi + 1]
    if T @ (q[k + 1] - q[k - 1]) < 0.0:
        q, theta, d, S = q[::-1], theta[::-1], d[::-1], S[-1] - S[::-1]
    return ContactCurve(q=q, S=S, theta=theta, d=d)


@dataclass(frozen=True)
class ExcursionBounds:
    """What the geometry allows the hybrid task's contact-angle excursion [deg]: ``limit``,
    the largest range over any stretch of the branch one stroke long; ``expected``, the
    range over the stretch the phase of ``s_d`` at the switch picks from the switch
    configuration (None where a stretch leaves the branch). Both hold for exact tracking of
    ``s_d`` along a curve of constant ``‖τ_c‖ = f_d``. In the paper's run the measured
    excursion exceeds ``expected`` by about 1° (seeds 0–19: 12.5–12.9° against 11.1–11.7°,
    tests allow 0–2°) and stays under ``limit``: the
    tracking error of ``s`` and the oscillation of the force (the normal force varies by
    36–39 % of its mean, which moves the link across the curve) are not in the bound."""

    limit: float | None
    expected: float | None


def excursion_bounds(
    model: Planar2R, circle: CircleObstacle, task: HybridTask, q_switch: FloatArray, t_switch: float
) -> ExcursionBounds:
    """Bounds on the contact-angle excursion for a hybrid task switched on at ``t_switch``
    [s] in configuration ``q_switch`` (2,) [rad]; see the module notes."""
    if task.s_amplitude == 0.0 or task.s_frequency == 0.0:
        return ExcursionBounds(0.0, 0.0)
    curve = contact_curve(model, circle, task.f_d, q_switch)
    lo, hi = task.s_stroke(t_switch)
    S_sw = curve.locate(q_switch)
    return ExcursionBounds(
        limit=curve.limit_deg(hi - lo),
        expected=curve.range_deg(S_sw + lo, S_sw + hi),
    )


def straight_arm_contact_q1(model: Planar2R, circle: CircleObstacle) -> float:
    """``q1`` [rad] at which the stretched arm (``q2 = 0``), turning counter-clockwise from
    ``q1 = 0``, first touches ``circle`` along its length (tangency of the ray from joint 1).
    Raises ``ValueError`` when the tangent point lies beyond the tip (a first contact with
    the tip itself is not this case) or the circle contains joint 1."""
    l1, l2 = model.link_lengths
    c = np.asarray(circle.center, dtype=float)
    dist = float(np.hypot(*c))
    reach = math.sqrt(max(dist**2 - circle.radius**2, 0.0))
    if not circle.radius < dist or reach > l1 + l2:
        raise ValueError(f"the stretched arm never touches the circle at {c.tolist()} m")
    # arm direction (sin q1, −cos q1) at angle q1 − π/2; tangency at asin(ρ/|c|) before c
    return math.atan2(c[1], c[0]) + math.pi / 2 - math.asin(circle.radius / dist)


def free_motion_onset_s(omega: float, q_contact: float, q_goal: float, tau_f: float) -> float:
    """Time [s] at which joint 1, regulated from rest at 0 to ``q_goal`` [rad] by computed
    torque critically damped at ``omega`` [rad/s] and reading its velocity through a
    first-order filter ``tau_f`` [s] (the scenario's ``velocity_filter``), reaches
    ``q_contact`` [rad]: ``ë = −ω² e − 2ω v_f``, ``τ_f v̇_f = ė − v_f`` (linear; the 1 ms
    backward difference and the encoder counts add about 2 ms, measured)."""
    from scipy.integrate import solve_ivp

    if not 0.0 < q_contact < q_goal:
        raise ValueError(f"need 0 < q_contact < q_goal, got {q_contact!r}, {q_goal!r}")
    kp, kd = omega * omega, 2.0 * omega

    def rhs(_t: float, x: FloatArray) -> list[float]:
        qdd = kp * (q_goal - x[0]) - kd * (x[2] if tau_f > 0.0 else x[1])
        return [x[1], qdd, (x[1] - x[2]) / tau_f if tau_f > 0.0 else 0.0]

    def reached(_t: float, x: FloatArray) -> float:
        return float(x[0] - q_contact)

    reached.terminal = True  # type: ignore[attr-defined]
    sol = solve_ivp(rhs, (0.0, 100.0 / omega), [0.0, 0.0, 0.0], events=reached, rtol=1e-10,
                    atol=1e-12)  # fmt: skip
    return float(sol.t_events[0][0])


def timeline_omega_1(target_s: float, q_contact: float, q_goal: float, tau_f: float) -> float:
    """``ω₁`` [rad/s] whose :func:`free_motion_onset_s` is ``target_s`` [s]."""
    from scipy.optimize import brentq

    def miss(w: float) -> float:
        return free_motion_onset_s(w, q_contact, q_goal, tau_f) - target_s

    return float(brentq(miss, 0.5, 50.0, xtol=1e-10))


def run_excursion_bounds(
    scenario: Scenario, model: RobotModel, L: RunLog, t_sw: float
) -> ExcursionBounds | None:
    """:func:`excursion_bounds` of a run switched at ``t_sw`` [s] when they apply: a planar 2R
    with a hybrid task, one circle, and the switch configuration beside a link-2 tangency
    to it (not the tip, not link 1, not another obstacle); None otherwise."""
    k_sw = int(np.searchsorted(L.t, t_sw))
    obstacles = scenario.obstacles
    if (
        scenario.hybrid is None
        or not isinstance(model, Planar2R)
        or len(obstacles) != 1
        or not isinstance(obstacles[0], CircleObstacle)
        or int(L.contact_link[k_sw]) != 2
    ):
        return None
    try:
        return excursion_bounds(model, obstacles[0], scenario.hybrid, L.q[k_sw], t_sw)
    except ValueError:  # e.g. the tip on the circle: another contact curve
        return None


def contact_angle_deg(points: FloatArray, center: tuple[float, float]) -> FloatArray:
    """Polar angle [deg] ``(N,)`` of contact points ``(N, 3)`` [m] (world x–z, the paper's
    plane; nan where none) about a circle's ``center`` (2,) [m] — the paper's Fig. 8."""
    return np.degrees(np.arctan2(points[:, 2] - center[1], points[:, 0] - center[0]))
