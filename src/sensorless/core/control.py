"""Joint-space controllers: computed-torque regulation and the hybrid force/motion law.

The hybrid law (eqs. 11–17) is written for any ``n``: the residual direction ``r̂`` stands
for the joint-space contact normal, the ``n − 1`` columns of ``T`` span its orthogonal
complement (admissible motions, eq. 12) and

    τ = [M T, −r̂] u + c + g,   u = (u_s, u_f)                               eq. (15)
    u_s = ṡ_d + K_Ps (s_d − s) + K_Is ∫(s_d − s) dt                          eq. (17)
    u_f = f_d + (K_Pf − 1)(f_d − f) + K_If ∫(f_d − f) dt                     eq. (17)

with ``f = ‖r‖`` and ``s = T^# q̇ = Tᵀ q̇`` (``T`` orthonormal).

Small residual. ``r̂ = r/‖r‖`` is undefined as ``‖r‖ → 0`` (contact lost, or noise). Below
``r_min`` the controller keeps the last direction it trusted (``r̂`` and ``T``) and goes on
using ``f = ‖r‖``: there is no division by a small number, ``τ`` stays bounded by the same
expression as in contact, and the force loop, seeing ``f < f_d``, pushes back along the last
known normal — the natural way to regain a lost contact. The law refuses to start from a
residual below ``r_min`` (no direction has ever been trusted).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sensorless.config import FLAT
from sensorless.core.model import (
    FloatArray,
    RobotModel,
    check_positive_vector,
    check_scalar,
    check_vector,
)


class ComputedTorqueController:
    """Computed torque (feedback linearization): regulation to ``q_d`` or trajectory tracking.

    ``τ = M(q) [q̈_d + K_p (q_d − q) + K_d (q̇_d − q̇)] + C(q, q̇) q̇ + g(q)`` gives
    ``ë = −K_d ė − K_p e`` in free motion (``q̇_d = q̈_d = 0`` for regulation).

    Parameters
    ----------
    model : RobotModel
    Kp : float or (n,) array_like — proportional gains [1/s²], ``> 0``
    Kd : float or (n,) array_like — derivative gains [1/s], ``> 0``
    q_d : (n,) array_like — set point [rad]
    """

    def __init__(
        self, model: RobotModel, Kp: float | FloatArray, Kd: float | FloatArray, q_d: FloatArray
    ) -> None:
        self.model = model
        self.Kp = check_positive_vector("Kp", Kp, model.n)
        self.Kd = check_positive_vector("Kd", Kd, model.n)
        self.q_d = check_vector("q_d", q_d, model.n)

    def update(
        self,
        q: FloatArray,
        qd: FloatArray,
        reference: tuple[FloatArray, FloatArray, FloatArray] | None = None,
    ) -> FloatArray:
        """Torque ``(n,)`` [N·m] from measured ``q`` (n,) [rad] and ``qd`` (n,) [rad/s].

        ``reference = (q_d, q̇_d, q̈_d)``, each ``(n,)`` [rad, rad/s, rad/s²], tracks a
        trajectory and replaces the fixed set point for this sample.
        """
        m = self.model
        if reference is None:
            v = self.Kp * (self.q_d - q) - self.Kd * qd
        else:
            q_d, qd_d, qdd_d = reference
            v = qdd_d + self.Kp * (q_d - q) + self.Kd * (qd_d - qd)
        return m.M(q) @ v + m.nle(q, qd)


def tangent_basis(r_hat: FloatArray, T_prev: FloatArray | None = None) -> FloatArray:
    """Orthonormal basis ``T`` ``(n, n−1)`` of the null space of ``r̂ᵀ`` (eq. 12).

    The paper leaves ``T`` open up to an orthogonal change of basis (for ``n = 2``, its sign,
    and so the sign of ``s``). Without ``T_prev`` the rule fixes its orientation:
    ``(r̂, T)`` is a right-handed basis of joint space, ``det[r̂ T] = +1`` — for ``n = 2``
    ``T = (−r̂2, r̂1)``, ``r̂`` turned by +90°; for ``n > 2`` the other columns of the
    Householder reflection taking ``e_n`` to ``±r̂``, the first one negated when needed.
    With ``T_prev`` it is the orthonormal basis closest to ``T_prev`` (polar factor of its
    projection), so ``T`` — and hence the sign and meaning of ``s`` — varies continuously
    as ``r̂`` turns.
    """
    n = r_hat.size
    if T_prev is None:
        if n == 2:
            return np.array([[-r_hat[1]], [r_hat[0]]])
        sign = 1.0 if r_hat[-1] >= 0 else -1.0
        v = sign * r_hat.copy()
        v[-1] += 1.0
        H = np.eye(n) - 2.0 * np.outer(v, v) / (v @ v)
        T = H[:, : n - 1].copy()
        if np.linalg.det(np.column_stack([r_hat, T])) < 0.0:
            T[:, 0] = -T[:, 0]
        return T
    P = T_prev - np.outer(r_hat, r_hat @ T_prev)
    U, _, Vt = np.linalg.svd(P, full_matrices=False)
    return U @ Vt


@dataclass(frozen=True)
class HybridCommand:
    """One sample of the hybrid law.

    Attributes
    ----------
    tau : (n,) ndarray — joint torque [N·m]
    f : float — measured ``‖r‖`` [N·m]
    s : (n−1,) ndarray — measured tangential velocity ``Tᵀ q̇`` [rad/s]
    r_hat : (n,) ndarray — contact direction used this sample
    direction_held : bool — ``‖r‖ < r_min``: the last trusted ``r̂`` was kept
    """

    tau: FloatArray
    f: float
    s: FloatArray
    r_hat: FloatArray
    direction_held: bool


@dataclass(frozen=True)
class HybridGains:
    """Gains of eq. (17), all ``> 0``; ``r_min`` [N·m] is the direction-trust floor."""

    K_Ps: float
    K_Is: float
    K_Pf: float
    K_If: float
    r_min: float

    def __post_init__(self) -> None:
        for name in ("K_Ps", "K_Is", "K_Pf", "K_If", "r_min"):
            check_scalar(f"HybridGains.{name}", getattr(self, name))


class HybridForceMotionController:
    """Joint-space hybrid force/motion control from the residual direction (eqs. 11–17).

    Use ``reset(r)`` at the switch, then ``update(dt, q, qd, r, s_d, sd_dot, f_d)`` per sample.
    """

    def __init__(self, model: RobotModel, gains: HybridGains) -> None:
        if model.n < 2:
            raise ValueError(f"hybrid force/motion control needs n >= 2 joints, got {model.n}")
        self.model = model
        self.gains = gains
        self._r_hat: FloatArray | None = None
        self._T: FloatArray | None = None
        self._int_s = np.zeros(model.n - 1)
        self._int_f = 0.0

    @property
    def T(self) -> FloatArray:
        """Current tangent basis ``(n, n−1)``."""
        if self._T is None:
            raise RuntimeError("HybridForceMotionController used before reset(r)")
        return self._T

    def reset(self, r: FloatArray) -> None:
        """Start from residual ``r`` (n,) [N·m]; zero the integrators. Needs ``‖r‖ ≥ r_min``."""
        r = check_vector("r", r, self.model.n)
        norm = float(np.linalg.norm(r))
        if norm < self.gains.r_min:
            raise ValueError(
                f"hybrid control needs a contact direction: ‖r‖ = {norm:.3g} N·m"
                f" < r_min = {self.gains.r_min} N·m"
            )
        self._r_hat = r / norm
        self._T = tangent_basis(self._r_hat)
        self._int_s = np.zeros(self.model.n - 1)
        self._int_f = 0.0

    def update(
        self,
        dt: float,
        q: FloatArray,
        qd: FloatArray,
        r: FloatArray,
        s_d: FloatArray,
        sd_dot: FloatArray,
        f_d: float,
    ) -> HybridCommand:
        """Torque of eq. (15).

        Parameters
        ----------
        dt : float — time since the previous update [s] (integrator step), ``>= 0``
        q, qd : (n,) ndarray — measured joint position [rad] and velocity [rad/s]
        r : (n,) ndarray — residual [N·m]
        s_d, sd_dot : (n−1,) ndarray — desired ``s`` [rad/s] and its derivative [rad/s²]
        f_d : float — desired ``‖τ_c‖`` [N·m]
        """
        if self._r_hat is None or self._T is None:
            raise RuntimeError("HybridForceMotionController.update called before reset(r)")
        if np.shape(s_d) != (self.model.n - 1,) or np.shape(sd_dot) != (self.model.n - 1,):
            raise ValueError(
                f"s_d and sd_dot must have shape ({self.model.n - 1},),"
                f" got {np.shape(s_d)} and {np.shape(sd_dot)}"
            )
        g = self.gains
        f = float(np.linalg.norm(r))
        held = f < g.r_min
        if not held:
            self._r_hat = r / f  # eq. (11)
            self._T = tangent_basis(self._r_hat, self._T)
        r_hat, T = self._r_hat, self._T
        s = T.T @ qd  # s = T^# q̇, T orthonormal
        e_s = s_d - s
        e_f = f_d - f
        self._int_s = self._int_s + dt * e_s
        self._int_f = self._int_f + dt * e_f
        u_s = sd_dot + g.K_Ps * e_s + g.K_Is * self._int_s  # eq. (17)
        u_f = f_d + (g.K_Pf - 1.0) * e_f + g.K_If * self._int_f  # eq. (17)
        m = self.model
        tau = m.M(q) @ (T @ u_s) - r_hat * u_f + m.nle(q, qd)  # eq. (15)
        return HybridCommand(tau=tau, f=f, s=s, r_hat=r_hat.copy(), direction_held=held)


HYBRID_PHASE_AFTER = ("none", "stop2")  # reactions after which the arm is still in contact
S_CLOCKS = ("run", "switch")  # what the t of s_d(t) is: see HybridTask


@dataclass(frozen=True)
class HybridTask:
    """References of the hybrid task (eq. 17), a scenario's ``[hybrid]`` table (the
    :class:`HybridGains` keys in it): ``f_d`` [N·m]; ``s_d`` has
    ``s_amplitude sin(2π s_frequency t)`` [rad/s] in tangent component ``s_component`` and
    0 in the others.

    ``s_clock`` says what ``t`` is. ``"run"`` (the default; our reading of the paper, which
    writes ``s_d(t) = 0.2 sin 0.2πt`` in the run's ``t`` and switches at ``t_sw = 4.133 s``):
    the time stamps given to the monitor, so ``s_d`` enters the loop at whatever phase it has
    at the switch — time stamps must then count from the start of the task (not from an
    epoch, where the phase would be arbitrary). ``"switch"``: ``t − t_sw``, so that ``s_d``
    starts from 0 and the first stroke always runs along ``+T`` — a bumpless start for a
    task without a timeline.

    ``after``: the reaction the hybrid phase follows (``"none"``, the paper's: the arm keeps
    regulating until the supervisor sees it quasi-static; ``"stop2"``: it stops along its
    path first); the task controller's reaction must be it.

    ``force_filter`` [s]: a first-order low-pass on the residual the law reads (0 = none).
    With the exact contact force the force loop of eq. (17) has no damping of its own
    (``m s³ + K_Pf k s + K_If k``); the lag of eq. (7) supplies ``(1 − K_Pf) k / K``, enough
    in the paper's soft contact but not with a stiff one and a fast observer, hence this
    filter."""

    gains: HybridGains = field(metadata=FLAT)  # a [hybrid] table holds its keys
    f_d: float
    after: str
    s_amplitude: float = 0.0
    s_frequency: float = 0.0
    s_component: int = 0
    force_filter: float = 0.0
    s_clock: str = "run"

    def __post_init__(self) -> None:
        check_scalar("HybridTask.f_d", self.f_d, "N·m")
        if self.after not in HYBRID_PHASE_AFTER:
            raise ValueError(
                f"HybridTask.after must be one of {', '.join(map(repr, HYBRID_PHASE_AFTER))},"
                f" got {self.after!r}"
            )
        check_scalar("HybridTask.s_amplitude", self.s_amplitude, "rad/s", allow_zero=True)
        check_scalar("HybridTask.s_frequency", self.s_frequency, "Hz", allow_zero=True)
        check_scalar("HybridTask.force_filter", self.force_filter, "s", allow_zero=True)
        if self.s_component < 0:
            raise ValueError(f"HybridTask.s_component must be >= 0, got {self.s_component}")
        if self.s_clock not in S_CLOCKS:
            raise ValueError(
                f"HybridTask.s_clock must be one of {', '.join(map(repr, S_CLOCKS))},"
                f" got {self.s_clock!r}"
            )

    def s_reference(self, t: float, t_switch: float, n_s: int) -> tuple[FloatArray, FloatArray]:
        """``(s_d, ṡ_d)``, each ``(n_s,)`` [rad/s, rad/s²], at time ``t`` [s] of a task
        switched on at ``t_switch`` [s]."""
        w = 2.0 * math.pi * self.s_frequency
        t_s = t if self.s_clock == "run" else t - t_switch
        s_d = np.zeros(n_s)
        sd_dot = np.zeros(n_s)
        s_d[self.s_component] = self.s_amplitude * math.sin(w * t_s)
        sd_dot[self.s_component] = self.s_amplitude * w * math.cos(w * t_s)
        return s_d, sd_dot

    def s_stroke(self, t_switch: float) -> tuple[float, float]:
        """Range ``(lo, hi)`` [rad] of ``∫_{t_sw}^t s_d dt`` over ``t ≥ t_sw``: how far along
        ``T`` the tangent reference takes the arm from the switch configuration. With
        ``s_d = A sin(ω t_s)`` it is ``(A/ω)(cos φ₀ − 1, cos φ₀ + 1)``, ``φ₀`` the phase at the
        switch (``ω t_sw`` on the run's clock, 0 with ``s_clock = "switch"``)."""
        w = 2.0 * math.pi * self.s_frequency
        if w == 0.0:
            return 0.0, 0.0
        c0 = math.cos(w * t_switch) if self.s_clock == "run" else 1.0
        a = self.s_amplitude / w
        return a * (c0 - 1.0), a * (c0 + 1.0)
