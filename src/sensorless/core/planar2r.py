"""Analytic planar 2R arm under gravity — the robot of the paper's Section V.

Conventions
-----------
* Base frame: ``x`` horizontal, ``y`` vertical **up**; gravity is ``(0, −g0)``.
* ``q1`` is the angle of link 1 measured counter-clockwise from the downward vertical and
  ``q2`` the angle of link 2 relative to link 1, so ``q = (0, 0)`` is the downward free
  equilibrium (paper, Sect. V) and ``q = (π/2, 0)`` is the arm stretched along ``+x``.
* Link ``k`` frame: ``x_k`` along the link (joint → tip), ``y_k`` its +90° rotation. A point
  at distance ``d`` from joint ``k`` along link ``k`` is what eqs. (9)–(10) call ``P_ck``.
* ``I1``, ``I2`` are the link inertias about their centres of mass (the paper does not say;
  this is the usual reading and makes ``I2 + m2 h2²`` the link-2 inertia about joint 2).

Units: SI — kg, m, kg·m², rad, N·m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from sensorless.core import native
from sensorless.core.model import FloatArray, as_shaped, check_scalar


@dataclass(frozen=True)
class Planar2RParams:
    """Inertial and geometric parameters of the 2R arm.

    Defaults are the paper's values (De Luca and Mattone 2005, footnote 2); ``g0`` is
    standard gravity [m/s²].
    """

    m1: float = 0.193  # kg (footnote 2)
    m2: float = 0.073  # kg (footnote 2)
    l1: float = 0.1492  # m (footnote 2)
    l2: float = 0.381  # m (footnote 2)
    I1: float = 0.0015  # kg·m², about the link-1 centre of mass (footnote 2)
    I2: float = 1.949e-4  # kg·m², about the link-2 centre of mass (footnote 2)
    h1: float = 0.1032  # m, joint 1 → CoM 1 along link 1 (footnote 2)
    h2: float = 0.084  # m, joint 2 → CoM 2 along link 2 (footnote 2)
    g0: float = 9.81  # m/s², standard gravity (not stated in the paper)

    def __post_init__(self) -> None:
        for name in ("m1", "m2", "l1", "l2", "I1", "I2", "h1", "h2"):
            check_scalar(f"Planar2RParams.{name}", getattr(self, name))
        check_scalar("Planar2RParams.g0", self.g0, "m/s²", allow_zero=True)
        if self.h1 > self.l1 or self.h2 > self.l2:
            raise ValueError("Planar2RParams: centre of mass must lie on the link (h_k <= l_k)")


class Planar2R(native.NativeTwin):
    """Closed-form dynamics and kinematics of the planar 2R arm (implements ``RobotModel``).

    Dynamic model (eq. 1) with, writing ``a = I1 + m1 h1² + I2 + m2 (l1² + h2²)``,
    ``b = m2 l1 h2``, ``δ = I2 + m2 h2²``::

        M = [[a + 2 b c2, δ + b c2], [δ + b c2, δ]]
        C = b s2 [[−q̇2, −(q̇1 + q̇2)], [q̇1, 0]]
        g = g0 [m1 h1 s1 + m2 (l1 s1 + h2 s12), m2 h2 s12]
    """

    n = 2

    def __init__(self, params: Planar2RParams | None = None) -> None:
        self.params = params if params is not None else Planar2RParams()
        p = self.params
        self._a = p.I1 + p.m1 * p.h1**2 + p.I2 + p.m2 * (p.l1**2 + p.h2**2)
        self._b = p.m2 * p.l1 * p.h2
        self._delta = p.I2 + p.m2 * p.h2**2
        self._g1 = p.g0 * (p.m1 * p.h1 + p.m2 * p.l1)
        self._g2 = p.g0 * p.m2 * p.h2
        self._choose_engine()

    def _choose_engine(self) -> None:
        """The engine, chosen once: the native core's closed form of this arm (same formulas,
        same order; :mod:`sensorless.core.native`) when it is available, else this class's."""
        ext = native.module()
        p = self.params
        self._native: Any = (
            None
            if ext is None
            else ext.Planar2R(p.m1, p.m2, p.l1, p.l2, p.I1, p.I2, p.h1, p.h2, p.g0)
        )

    @property
    def link_lengths(self) -> tuple[float, float]:
        """``(l1, l2)`` [m]."""
        return (self.params.l1, self.params.l2)

    # ------------------------------------------------------------------ dynamics
    def M(self, q: FloatArray) -> FloatArray:
        """Inertia matrix ``(2, 2)`` [kg·m²] at ``q`` ``(2,)`` [rad]."""
        q = as_shaped("q", q, 2)
        c2 = math.cos(q[1])
        m12 = self._delta + self._b * c2
        return np.array([[self._a + 2.0 * self._b * c2, m12], [m12, self._delta]])

    def C(self, q: FloatArray, qd: FloatArray) -> FloatArray:
        """Coriolis/centrifugal matrix ``(2, 2)`` [kg·m²/s], Christoffel symbols of ``M``."""
        q = as_shaped("q", q, 2)
        qd = as_shaped("qd", qd, 2)
        h = self._b * math.sin(q[1])
        return np.array([[-h * qd[1], -h * (qd[0] + qd[1])], [h * qd[0], 0.0]])

    def coriolis(self, q: FloatArray, qd: FloatArray) -> FloatArray:
        """``c(q, q̇) = C(q, q̇) q̇`` ``(2,)`` [N·m]."""
        q = as_shaped("q", q, 2)
        qd = as_shaped("qd", qd, 2)
        h = self._b * math.sin(q[1])
        return np.array([-h * (2.0 * qd[0] * qd[1] + qd[1] ** 2), h * qd[0] ** 2])

    def nle(self, q: FloatArray, qd: FloatArray) -> FloatArray:
        """``C(q, q̇) q̇ + g(q)`` ``(2,)`` [N·m]."""
        return self.coriolis(q, qd) + self.g(q)

    def g(self, q: FloatArray) -> FloatArray:
        """Generalized gravity ``(2,)`` [N·m]."""
        q = as_shaped("q", q, 2)
        s12 = math.sin(q[0] + q[1])
        return np.array([self._g1 * math.sin(q[0]) + self._g2 * s12, self._g2 * s12])

    def alpha(self, q: FloatArray, qd: FloatArray) -> FloatArray:
        """eq. (4): ``α_i = g_i − ½ q̇ᵀ (∂M/∂q_i) q̇`` ``(2,)`` [N·m] (equals ``g − Cᵀq̇``)."""
        q = as_shaped("q", q, 2)
        qd = as_shaped("qd", qd, 2)
        s12 = math.sin(q[0] + q[1])
        h = self._b * math.sin(q[1])
        return np.array(
            [
                self._g1 * math.sin(q[0]) + self._g2 * s12,
                self._g2 * s12 + h * qd[0] * (qd[0] + qd[1]),
            ]
        )

    def momentum(self, q: FloatArray, qd: FloatArray) -> FloatArray:
        """Generalized momentum ``p = M(q) q̇`` ``(2,)`` [N·m·s]."""
        q = as_shaped("q", q, 2)
        qd = as_shaped("qd", qd, 2)
        c2 = math.cos(q[1])
        m12 = self._delta + self._b * c2
        return np.array(
            [
                (self._a + 2.0 * self._b * c2) * qd[0] + m12 * qd[1],
                m12 * qd[0] + self._delta * qd[1],
            ]
        )

    def forward_dynamics(self, q: FloatArray, qd: FloatArray, tau: FloatArray) -> FloatArray:
        """``q̈ = M⁻¹(τ − c − g)`` ``(2,)`` [rad/s²] by the closed-form 2×2 inverse.

        ``tau`` ``(2,)`` [N·m] is the total generalized force (command plus contact).
        """
        q = as_shaped("q", q, 2)
        qd = as_shaped("qd", qd, 2)
        tau = as_shaped("tau", tau, 2)
        return np.array(self.forward_dynamics_scalar(q[0], q[1], qd[0], qd[1], tau[0], tau[1]))

    def forward_dynamics_scalar(
        self, q1: float, q2: float, qd1: float, qd2: float, tau1: float, tau2: float
    ) -> tuple[float, float]:
        """:meth:`forward_dynamics` on scalars (rad, rad/s, N·m → rad/s²), the same
        arithmetic: what an integrator calls several times per step."""
        s2, c2 = math.sin(q2), math.cos(q2)
        s1, s12 = math.sin(q1), math.sin(q1 + q2)
        h = self._b * s2
        m11 = self._a + 2.0 * self._b * c2
        m12 = self._delta + self._b * c2
        m22 = self._delta
        b1 = tau1 + h * (2.0 * qd1 * qd2 + qd2**2) - self._g1 * s1 - self._g2 * s12
        b2 = tau2 - h * qd1**2 - self._g2 * s12
        det = m11 * m22 - m12 * m12
        return (m22 * b1 - m12 * b2) / det, (m11 * b2 - m12 * b1) / det

    def kinetic_energy(self, q: FloatArray, qd: FloatArray) -> float:
        """``½ q̇ᵀ M q̇`` [J]."""
        return 0.5 * float(qd @ self.M(q) @ qd)

    def potential_energy(self, q: FloatArray) -> float:
        """Gravity potential [J], zero with both centres of mass at the base height."""
        p = self.params
        return -p.g0 * (
            p.m1 * p.h1 * math.cos(q[0])
            + p.m2 * (p.l1 * math.cos(q[0]) + p.h2 * math.cos(q[0] + q[1]))
        )

    # ---------------------------------------------------------------- kinematics
    def _check_link_point(self, link: int, d: float) -> None:
        if link not in (1, 2):
            raise ValueError(f"link must be 1 or 2, got {link!r}")
        length = self.params.l1 if link == 1 else self.params.l2
        if not (math.isfinite(d) and 0.0 <= d <= length):
            raise ValueError(f"d must lie in [0, {length}] m on link {link}, got {d!r}")

    def joint_position(self, q: FloatArray, joint: int) -> FloatArray:
        """Position ``(2,)`` [m] of joint ``joint`` (1, 2) or of the tip (3) in the base frame."""
        if joint == 1:
            return np.zeros(2)
        p1 = self.params.l1 * np.array([math.sin(q[0]), -math.cos(q[0])])
        if joint == 2:
            return p1
        if joint == 3:
            return p1 + self.params.l2 * np.array([math.sin(q[0] + q[1]), -math.cos(q[0] + q[1])])
        raise ValueError(f"joint must be 1, 2 or 3 (tip), got {joint!r}")

    def R(self, q: FloatArray, link: int) -> FloatArray:
        """Rotation ``⁰R_k`` ``(2, 2)``, link-``k`` frame to base frame (columns ``x_k, y_k``)."""
        if link not in (1, 2):
            raise ValueError(f"link must be 1 or 2, got {link!r}")
        th = q[0] if link == 1 else q[0] + q[1]
        s, c = math.sin(th), math.cos(th)
        return np.array([[s, c], [-c, s]])

    def point(self, q: FloatArray, link: int, d: float) -> FloatArray:
        """Base-frame position ``(2,)`` [m] of the point at distance ``d`` [m] along ``link``."""
        self._check_link_point(link, d)
        return self.joint_position(q, link) + d * self.R(q, link)[:, 0]

    def jacobian(self, q: FloatArray, link: int, d: float) -> FloatArray:
        """Linear Jacobian ``J_c`` ``(2, 2)`` [m/rad] of the point ``(link, d)``: ``ṗ = J_c q̇``.

        Columns beyond ``link`` are zero; ``J_cᵀ F`` is the joint torque of eq. (2).
        """
        self._check_link_point(link, d)
        p = self.point(q, link, d)
        J = np.zeros((2, 2))
        for j in range(link):
            rel = p - self.joint_position(q, j + 1)
            J[:, j] = (-rel[1], rel[0])  # ẑ × (p − p_j)
        return J
