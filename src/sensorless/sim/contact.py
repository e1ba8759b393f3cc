"""Compliant, frictionless contact between the links of a planar arm and circular obstacles.

A link is the segment from its joint to the next joint (or the tip). Against a circle of
centre ``C`` and radius ``ρ`` the contact point ``P`` is the point of the segment closest to
``C`` (exact geometry: the deepest point of the link inside the circle); the penetration is
``δ = ρ − |P − C|`` and, when ``δ > 0``, the force on the link is ``F = f_n n`` with
``n = (P − C)/|P − C|`` the outward obstacle normal and ``f_n = max(0, K_c δ + D_c δ̇)``.
The ``max`` is the unilateral nature of contact (an obstacle cannot pull), not a clip of data.
Units: m, m/s, N, N/m, N·s/m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sensorless.core.model import FloatArray
from sensorless.core.planar2r import Planar2R
from sensorless.sim.obstacles import CircleObstacle


@dataclass(frozen=True)
class ContactState:
    """Total contact effect on the arm and a description of the dominant contact.

    Attributes
    ----------
    tau_c : (2,) ndarray — joint torque of all contacts, eq. (2) [N·m]
    n_contacts : int — number of (link, obstacle) pairs in contact
    link : int — link of the strongest contact (0 if none)
    d : float — its distance from the link's joint [m] (nan if none)
    point : (2,) ndarray — its position in the base frame [m] (nan if none)
    normal_force : float — its normal force ``f_n`` [N] (0 if none)
    penetration : float — its ``δ`` [m] (0 if none)
    angle : float — polar angle of the contact point about the obstacle centre [rad] (nan)
    spring_energy : float — ``Σ ½ K_c δ²`` over all contacts [J]
    """

    tau_c: FloatArray
    n_contacts: int
    link: int
    d: float
    point: FloatArray
    normal_force: float
    penetration: float
    angle: float
    spring_energy: float


NO_CONTACT_POINT = np.array([math.nan, math.nan])
Pair = FloatArray | tuple[float, float]  # (2,): a joint vector, as an array or two floats


def _scan(
    model: Planar2R, obstacles: tuple[CircleObstacle, ...], q: Pair, qd: Pair
) -> tuple[float, float, int, float, tuple[float, int, float, float, float, float, float]]:
    """Scalar core shared by the plant's right-hand side and the logged contact state."""
    l1, l2 = model.link_lengths
    s1, c1 = math.sin(q[0]), math.cos(q[0])
    s12, c12 = math.sin(q[0] + q[1]), math.cos(q[0] + q[1])
    x1, y1 = l1 * s1, -l1 * c1  # joint 2
    # velocity of joint 2 and angular velocities (planar): v(P) = v_joint + ω ẑ × (P − joint)
    w1, w12 = qd[0], qd[0] + qd[1]
    vx1, vy1 = w1 * (-y1), w1 * x1
    tau1 = tau2 = 0.0
    count = 0
    spring = 0.0
    best = (0.0, 0, math.nan, math.nan, math.nan, 0.0, math.nan)
    links = ((1, 0.0, 0.0, s1, -c1, l1, 0.0, 0.0, w1), (2, x1, y1, s12, -c12, l2, vx1, vy1, w12))
    for obs in obstacles:
        cx, cy = obs.center
        rho = obs.radius
        for link, ax, ay, ex, ey, length, vax, vay, w in links:
            u = (cx - ax) * ex + (cy - ay) * ey
            u = 0.0 if u < 0.0 else (length if u > length else u)  # closest point on segment
            px, py = ax + u * ex, ay + u * ey
            nx, ny = px - cx, py - cy
            dist = math.hypot(nx, ny)
            pen = rho - dist
            if pen <= 0.0 or dist == 0.0:
                continue
            nx, ny = nx / dist, ny / dist
            fn = obs.stiffness * pen
            if obs.damping > 0.0:
                vpx = vax - w * (py - ay)
                vpy = vay + w * (px - ax)
                fn -= obs.damping * (vpx * nx + vpy * ny)  # δ̇ = −n·v_P
                if fn < 0.0:
                    fn = 0.0
            fx, fy = fn * nx, fn * ny
            count += 1
            spring += 0.5 * obs.stiffness * pen * pen
            # τ = J_Pᵀ F, J columns ẑ × (P − p_j)
            tau1 += -py * fx + px * fy
            if link == 2:
                tau2 += -(py - ay) * fx + (px - ax) * fy
            if fn > best[0]:
                best = (fn, link, u, px, py, pen, math.atan2(ny, nx))
    return tau1, tau2, count, spring, best


def contact_torque(
    model: Planar2R, obstacles: tuple[CircleObstacle, ...], q: Pair, qd: Pair
) -> tuple[float, float]:
    """Joint torque ``τ_c`` [N·m] of all contacts at ``q`` (2,) [rad], ``qd`` (2,) [rad/s]."""
    tau1, tau2, _, _, _ = _scan(model, obstacles, q, qd)
    return tau1, tau2


def contact_state(
    model: Planar2R, obstacles: tuple[CircleObstacle, ...], q: FloatArray, qd: FloatArray
) -> ContactState:
    """Contact torque and dominant contact at state ``q`` (2,) [rad], ``qd`` (2,) [rad/s]."""
    tau1, tau2, count, spring, best = _scan(model, obstacles, q, qd)
    fn, link, u, px, py, pen, ang = best
    return ContactState(
        tau_c=np.array([tau1, tau2]),
        n_contacts=count,
        link=link,
        d=u,
        point=np.array([px, py]) if link else NO_CONTACT_POINT,
        normal_force=fn,
        penetration=pen if link else 0.0,
        angle=ang,
        spring_energy=spring,
    )
