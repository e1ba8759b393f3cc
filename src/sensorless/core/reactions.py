"""What the arm does once a collision has latched: the reaction strategies.

Each strategy is a small object with explicit state: :meth:`Reaction.start` at the first
sample after the latch (time, measured state, residual, the reference that was running),
then :meth:`Reaction.torque` every sample until the task is restarted. Every torque is
clipped to the joints' effort limits (``limits``, the URDF's), and every strategy is safe
as ‖r‖ → 0 (the residual only ever scales a term that then vanishes).

Names, equations and sources:

* ``none`` — the task goes on (what a robot without detection does).
* ``stop0`` — IEC 60204-1 stop category 0, power removed and brakes applied. The plants
  model no brakes: the joints are braked at their effort limits to the pose of the latch
  (computed torque on ``q_latch``, clipped), as a brake's torque decelerates a joint and
  then holds it.
* ``stop1`` / ``stop2`` — IEC 60204-1 categories 1 and 2, a controlled stop along the path
  (:class:`~sensorless.core.trajectory.ControlledStop`), then the stopped pose is held:
  category 1 removes power at standstill and the brakes hold the pose, category 2 keeps the
  drives holding it. The plants cannot tell a brake holding a pose from a drive holding it,
  so both give the same motion here; they differ in what a real cell does after a fault.
* ``floating`` — gravity compensation, ``τ = g(q) − M(q) K_v q̇``: the arm yields to the
  contact (De Luca et al., IROS 2006; DLR's lightweight arms).
* ``torque_reflex`` — ``τ = g(q) + K_R r − M(q) K_v q̇`` (De Luca et al., IROS 2006, eq. 14):
  the residual, an estimate of the external torque, is fed back so that the arm moves with
  the contact force, away from the obstacle. ``K_R`` [-] > 0 per joint.

  Both add a joint damping ``M(q) K_v q̇`` (``K_v`` [1/s], ``ReactionSettings.reflex_damping``; 0
  gives the published laws). Without it, an arm pushed away keeps the speed it was given
  and drifts on. Here that drift took a joint of the Panda past its position limit at
  1.5× its velocity limit after a 0.5 m/s clamp.
* ``admittance`` — the admittance reflex ``q̇_d = K_R r``, integrated to ``q_d``, tracked
  by computed torque (Haddadin et al., IROS 2008; survey of Haddadin, De Luca and
  Albu-Schäffer, T-RO 2017, sec. VI): the arm retracts along the residual direction.
  ``K_R`` [rad/(N·m·s)] > 0.
* ``reversal`` — stop along the path (category 2) and then move back along it for
  ``reverse_time`` [s] of path (ABB's "retract after collision").
* ``hybrid`` — the paper's reaction (Sect. IV): stop along the path (as ``stop2``); once the
  supervisor sees the arm quasi-static in contact, the switch to hybrid force/motion
  control (eqs. 11–17, :class:`~sensorless.core.control.HybridForceMotionController`,
  run by :class:`~sensorless.core.monitor.TaskController` with a hybrid task) keeps the
  contact at the force ``f_d``.

Units: SI; every array ``(n,)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sensorless.core.control import ComputedTorqueController
from sensorless.core.model import FloatArray, RobotModel, check_positive_vector, check_scalar
from sensorless.core.trajectory import (
    ControlledStop,
    JointReference,
    PathPoint,
    StraightPath,
    quintic,
)

REACTIONS = (
    "none", "stop0", "stop1", "stop2", "floating", "torque_reflex", "admittance", "reversal",
)  # fmt: skip


def effort_limits_vector(limits: object, n: int) -> FloatArray:
    """``limits`` as ``(n,)`` effort limits [N·m], each > 0 (``inf``: none), else
    ``ValueError`` naming them."""
    arr = np.asarray(limits, dtype=float)
    if arr.shape != (n,) or np.any(np.isnan(arr)) or np.any(arr <= 0.0):
        raise ValueError(f"limits must be {n} effort limits > 0 N·m (inf: none), got {limits!r}")
    return arr


class Reaction:
    """Base of the strategies: clipping to the effort limits and the common state.

    Parameters
    ----------
    model : RobotModel
    ct : ComputedTorqueController — the free-motion law (its gains track the reaction's
        references)
    limits : (n,) effort limits [N·m], > 0, or None (no clipping)
    """

    name = "reaction"

    def __init__(
        self, model: RobotModel, ct: ComputedTorqueController, limits: FloatArray | None
    ) -> None:
        self.model, self.ct = model, ct
        self.limits = None if limits is None else effort_limits_vector(limits, model.n)
        self.t0 = math.nan  # time of the first sample of the reaction [s]

    def start(self, t: float, q: FloatArray, qd: FloatArray, r: FloatArray,
              reference: JointReference) -> None:  # fmt: skip
        """Begin at time ``t`` [s] from measured ``q``, ``qd``, residual ``r`` (n,), with
        ``reference`` the task's reference at the latch."""
        self.t0 = float(t)
        self.reference = reference

    def clip(self, tau: FloatArray) -> FloatArray:
        """``tau`` (n,) [N·m] within ± the effort limits."""
        return tau if self.limits is None else np.clip(tau, -self.limits, self.limits)

    def torque(self, t: float, q: FloatArray, qd: FloatArray,
               r: FloatArray) -> tuple[FloatArray, FloatArray]:  # fmt: skip
        """``(τ, q_ref)``: the torque [N·m] and the joint reference it tracks [rad] (nan
        where none)."""
        q_ref, qd_ref, qdd_ref = self.reference.sample(t)
        return self.clip(self.ct.update(q, qd, (q_ref, qd_ref, qdd_ref))), q_ref


class NoReaction(Reaction):
    """``none``: the task's reference goes on."""

    name = "none"


class HoldPose:
    """A pose held: ``(q_d, 0, 0)`` at every time."""

    def __init__(self, q: FloatArray) -> None:
        self.q = np.array(q, dtype=float)
        self._zero = np.zeros_like(self.q)

    def sample(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        return self.q.copy(), self._zero.copy(), self._zero.copy()


class StopCategory0(Reaction):
    """``stop0``: braked at the effort limits to the pose of the latch (module docstring)."""

    name = "stop0"

    def start(
        self, t: float, q: FloatArray, qd: FloatArray, r: FloatArray, reference: JointReference
    ) -> None:
        super().start(t, q, qd, r, reference)
        self.reference = HoldPose(q)


class ControlledStopReaction(Reaction):
    """``stop1`` / ``stop2``: stop along the path in ``stop_time`` [s], then hold the pose
    (``category`` 1: brakes hold it, 2: the drives; the same motion in the plants)."""

    def __init__(
        self,
        model: RobotModel,
        ct: ComputedTorqueController,
        limits: FloatArray | None,
        category: int,
        stop_time: float,
    ) -> None:
        super().__init__(model, ct, limits)
        if category not in (1, 2):
            raise ValueError(f"stop category must be 1 or 2 here, got {category!r}")
        self.category = category
        self.name = f"stop{category}"
        self.stop_time = check_scalar("stop_time", stop_time, "s")

    def start(
        self, t: float, q: FloatArray, qd: FloatArray, r: FloatArray, reference: JointReference
    ) -> None:
        super().start(t, q, qd, r, reference)
        if isinstance(reference, StraightPath) and reference.move_time > 0.0:
            self.reference = ControlledStop(reference, t, self.stop_time)
        else:  # a set point, or a reference without a path: stop where it is
            self.reference = HoldPose(q)


class Floating(Reaction):
    """``floating``: ``τ = g(q) − M(q) K_v q̇``, gravity compensation and joint damping
    ``K_v`` [1/s] >= 0."""

    name = "floating"

    def __init__(
        self,
        model: RobotModel,
        ct: ComputedTorqueController,
        limits: FloatArray | None,
        damping: float = 0.0,
    ) -> None:
        super().__init__(model, ct, limits)
        self.damping = check_scalar("damping", damping, "1/s", allow_zero=True)

    def yielding(self, q: FloatArray, qd: FloatArray) -> FloatArray:
        """``g(q) − M(q) K_v q̇`` [N·m]."""
        tau = self.model.g(q)
        if self.damping > 0.0:
            tau = tau - self.model.M(q) @ (self.damping * qd)
        return tau

    def torque(
        self, t: float, q: FloatArray, qd: FloatArray, r: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        return self.clip(self.yielding(q, qd)), np.full(self.model.n, math.nan)


class TorqueReflex(Floating):
    """``torque_reflex``: ``τ = g(q) + K_R r − M(q) K_v q̇`` with ``K_R`` (n,) [-] > 0."""

    name = "torque_reflex"

    def __init__(
        self,
        model: RobotModel,
        ct: ComputedTorqueController,
        limits: FloatArray | None,
        K_R: float | FloatArray,
        damping: float = 0.0,
    ) -> None:
        super().__init__(model, ct, limits, damping)
        self.K_R = check_positive_vector("K_R", K_R, model.n)

    def torque(
        self, t: float, q: FloatArray, qd: FloatArray, r: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        tau = self.yielding(q, qd) + self.K_R * r
        return self.clip(tau), np.full(self.model.n, math.nan)


class AdmittanceReflex(Reaction):
    """``admittance``: ``q̇_d = K_R r``, ``q_d = q_latch + ∫ q̇_d dt``, tracked by computed
    torque; ``K_R`` (n,) [rad/(N·m·s)] > 0, ``max_speed`` [rad/s] bounds ``|q̇_d|``."""

    name = "admittance"

    def __init__(
        self,
        model: RobotModel,
        ct: ComputedTorqueController,
        limits: FloatArray | None,
        K_R: float | FloatArray,
        max_speed: float = 1.0,
    ) -> None:
        super().__init__(model, ct, limits)
        self.K_R = check_positive_vector("K_R", K_R, model.n)
        self.max_speed = check_scalar("max_speed", max_speed, "rad/s")

    def start(
        self, t: float, q: FloatArray, qd: FloatArray, r: FloatArray, reference: JointReference
    ) -> None:
        super().start(t, q, qd, r, reference)
        self.q_d = np.array(q, dtype=float)
        self.t_prev = float(t)

    def torque(
        self, t: float, q: FloatArray, qd: FloatArray, r: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        qd_d = np.clip(self.K_R * r, -self.max_speed, self.max_speed)
        self.q_d = self.q_d + qd_d * (t - self.t_prev)
        self.t_prev = float(t)
        tau = self.ct.update(q, qd, (self.q_d, qd_d, np.zeros(self.model.n)))
        return self.clip(tau), self.q_d.copy()


class PathReversal(Reaction):
    """``reversal``: stop along the path in ``stop_time`` [s], then retrace it backwards
    over ``reverse_time`` [s] of path (a quintic in the path parameter) and hold."""

    name = "reversal"

    def __init__(
        self,
        model: RobotModel,
        ct: ComputedTorqueController,
        limits: FloatArray | None,
        stop_time: float,
        reverse_time: float,
    ) -> None:
        super().__init__(model, ct, limits)
        self.stop_time = check_scalar("stop_time", stop_time, "s")
        self.reverse_time = check_scalar("reverse_time", reverse_time, "s")

    def start(
        self, t: float, q: FloatArray, qd: FloatArray, r: FloatArray, reference: JointReference
    ) -> None:
        super().start(t, q, qd, r, reference)
        self.path = reference if isinstance(reference, StraightPath) else None
        if self.path is None or self.path.move_time == 0.0:
            self.reference = HoldPose(q)
            self.path = None
            return
        self.stop = ControlledStop(self.path, t, self.stop_time)
        self.s_end = self.stop.rest.s  # path parameter at rest
        self.s_back = max(self.s_end - self.path.point(t).sd * self.reverse_time, 0.0)

    def torque(
        self, t: float, q: FloatArray, qd: FloatArray, r: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        if self.path is None:
            return super().torque(t, q, qd, r)
        t_rev = self.t0 + self.stop.duration
        if t < t_rev:
            ref = self.stop.sample(t)
        else:  # back along the path: s from s_end to s_back, a quintic over reverse_time
            u, ud, udd = quintic(t, t_rev, self.reverse_time)
            ds = self.s_back - self.s_end
            ref = self.path.at(PathPoint(self.s_end + ds * u, ds * ud, ds * udd))
        return self.clip(self.ct.update(q, qd, ref)), ref[0]


@dataclass(frozen=True)
class ReactionSettings:
    """Parameters of the strategies, named as a scenario's ``[free_motion]`` names them:
    ``stop_time`` [s] (categories 1, 2, reversal), ``reflex_gain`` ``K_R`` [-] (torque
    reflex), ``admittance_gain`` ``K_R`` [rad/(N·m·s)] and ``retract_speed`` [rad/s], the
    bound of ``q̇_d`` (admittance), ``reverse_time`` [s] (reversal), ``reflex_damping``
    ``K_v`` [1/s] (floating and torque reflex; 0: the published laws)."""

    stop_time: float = 0.1
    reflex_gain: float = 1.0
    admittance_gain: float = 0.05
    retract_speed: float = 1.0
    reverse_time: float = 0.3
    reflex_damping: float = 5.0

    def __post_init__(self) -> None:
        for name in (
            "stop_time",
            "reflex_gain",
            "admittance_gain",
            "retract_speed",
            "reverse_time",
        ):
            check_scalar(f"ReactionSettings.{name}", getattr(self, name))
        check_scalar("ReactionSettings.reflex_damping", self.reflex_damping, "1/s", True)


def make_reaction(
    name: str,
    model: RobotModel,
    ct: ComputedTorqueController,
    limits: FloatArray | None,
    settings: ReactionSettings | None = None,
) -> Reaction:
    """The strategy ``name`` (one of :data:`REACTIONS`)."""
    s = settings or ReactionSettings()
    if name == "none":
        return NoReaction(model, ct, limits)
    if name == "stop0":
        return StopCategory0(model, ct, limits)
    if name in ("stop1", "stop2"):
        stop = ControlledStopReaction(model, ct, limits, 1 if name == "stop1" else 2, s.stop_time)
        stop.name = name
        return stop
    if name == "floating":
        return Floating(model, ct, limits, s.reflex_damping)
    if name == "torque_reflex":
        return TorqueReflex(model, ct, limits, s.reflex_gain, s.reflex_damping)
    if name == "admittance":
        return AdmittanceReflex(model, ct, limits, s.admittance_gain, s.retract_speed)
    if name == "reversal":
        return PathReversal(model, ct, limits, s.stop_time, s.reverse_time)
    raise ValueError(f"reaction must be one of {REACTIONS}, got {name!r}")
