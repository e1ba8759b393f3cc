"""The closed loop a robot runs every sample, as one object.

``CollisionMonitor.step(t, q, qd, tau_applied)``::

    observer (eq. 5) → residual filter → thresholds (contact level θ, collision level) →
    arming, latch, isolation (eq. 8), events → supervisor → controller (CT / stop / eq. 15)

Vocabulary (as libfranka and ros2_control use it): *contact* is ``|r_i| > θ_i`` now and
clears by itself; *collision* is ``|r_i| > collision_factor · θ_i`` and stays latched until an
explicit :meth:`CollisionMonitor.recover`. Every latch and recovery is kept in
:attr:`CollisionMonitor.collisions`, every contact event in :attr:`CollisionMonitor.events`:
nothing is erased.

Everything is validated once at construction; a sample costs the same whatever the window
lengths (ring buffers, :mod:`sensorless.core.filters`), and the record a step returns holds
copies, never the monitor's own state.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from sensorless.core.control import (
    ComputedTorqueController,
    HybridForceMotionController,
    HybridTask,
)
from sensorless.core.detection import ThresholdLevels
from sensorless.core.events import MERGE_GAP, ContactEvent, EventTracker
from sensorless.core.faults import FaultCheck, FaultRecord, SensorLimits
from sensorless.core.filters import LowPass
from sensorless.core.model import FloatArray, RobotModel, as_shaped, check_scalar, check_time
from sensorless.core.observer import MomentumObserver
from sensorless.core.reactions import REACTIONS, Reaction, ReactionSettings, make_reaction
from sensorless.core.supervisor import Phase, Supervisor
from sensorless.core.trajectory import JointReference, StraightPath

ON_COLLISION = REACTIONS  # what the task controller may do on a latched collision
HISTORY = 10_000  # events, collisions and faults a monitor keeps (ring buffers)


@dataclass(frozen=True)
class ControlOutput:
    """One sample of :class:`TaskController`: torque ``tau`` (n,) [N·m], free-motion
    reference ``q_ref`` (n,) [rad] (nan in hybrid), ``f`` = ‖r‖ the controller reads [N·m],
    ``s``, ``s_d`` (n−1,) [rad/s] measured and desired tangent velocity (hybrid only)."""

    tau: FloatArray
    q_ref: FloatArray
    f: float
    s: FloatArray | None
    s_d: FloatArray | None


class TaskController:
    """What the arm is asked to do, per phase: computed-torque tracking of ``reference`` in
    FREE; from a latched collision, the reaction ``on_collision``
    (:mod:`sensorless.core.reactions`: ``none``, ``stop0``, ``stop1``, ``stop2``,
    ``floating``, ``torque_reflex``, ``admittance``, ``reversal``); given a ``hybrid`` task,
    whose ``after`` must be that reaction (``none`` or ``stop2``), the hybrid law
    (eqs. 15–17) in HYBRID, from the first HYBRID sample whose residual has
    ``‖r‖ >= r_min`` (the reaction's torque until then).

    Parameters
    ----------
    model : RobotModel
    ct : ComputedTorqueController — free-motion law
    reference : StraightPath — free-motion reference
    period : float — control period [s] (the force filter's sample time)
    on_collision : str — the reaction;  stop_time : float [s] (stops and reversal)
    hybrid : HybridTask, optional — the task after the switch (needs a supervisor)
    limits : (n,) effort limits [N·m], optional — every reaction's torque stays within them
    settings : ReactionSettings, optional — the reactions' gains (``stop_time`` overrides
        its own)
    """

    def __init__(
        self,
        model: RobotModel,
        ct: ComputedTorqueController,
        reference: StraightPath,
        period: float,
        on_collision: str = "none",
        stop_time: float = 0.1,
        hybrid: HybridTask | None = None,
        limits: FloatArray | None = None,
        settings: ReactionSettings | None = None,
    ) -> None:
        if on_collision not in ON_COLLISION:
            raise ValueError(f"on_collision must be one of {ON_COLLISION}, got {on_collision!r}")
        if hybrid is not None and hybrid.after != on_collision:
            raise ValueError(
                f"the hybrid task follows the reaction {hybrid.after!r} (HybridTask.after), but"
                f" on_collision = {on_collision!r}: give them equal"
            )
        check_scalar("stop_time", stop_time, "s")
        n = model.n
        if hybrid is not None and not 0 <= hybrid.s_component < n - 1:
            raise ValueError(f"hybrid s_component must be in 0..{n - 2}, got {hybrid.s_component}")
        self.model, self.ct, self.path = model, ct, reference
        self.period = check_scalar("period", period, "s")
        self.on_collision, self.stop_time = on_collision, float(stop_time)
        settings = replace(settings or ReactionSettings(), stop_time=float(stop_time))
        self.reaction: Reaction = make_reaction(on_collision, model, ct, limits, settings)
        self._reacting = self._react_started = False
        self._react_at = math.nan
        self.task = hybrid
        self.hybrid = HybridForceMotionController(model, hybrid.gains) if hybrid else None
        self._force_lp = LowPass(period, hybrid.force_filter if hybrid else 0.0)
        self._force_lp.reset(np.zeros(n))
        self._reference: JointReference = reference
        self._t_switch: float | None = None
        self._t_prev = math.nan
        self._nan = np.full(n, math.nan)

    def collided(self, t: float) -> None:
        """A collision latched at ``t`` [s]: the reaction starts (at the next :meth:`update`,
        which has the measured state); a reaction under way goes on."""
        if not self._reacting:
            self._reacting, self._react_at = True, float(t)
            self._react_started = False

    def _can_start(self, r_ctrl: FloatArray, task: HybridTask) -> bool:
        """The hybrid law needs a trusted direction, ``‖r‖ >= r_min``; until the residual it
        reads has one, computed torque goes on (never an exception in the loop)."""
        return float(np.sqrt(r_ctrl.dot(r_ctrl))) >= task.gains.r_min

    def restart(self, reference: StraightPath) -> None:
        """Resume free motion on a new ``reference`` (e.g. from the stopped pose after a
        recovery); the hybrid task, if one ran, starts afresh at the next switch."""
        if reference.q_goal.size != self.model.n:
            raise ValueError(
                f"reference has {reference.q_goal.size} joints, the model {self.model.n}"
            )
        self.path = self._reference = reference
        self._t_switch = None
        self._reacting = False

    def update(
        self, t: float, q: FloatArray, qd: FloatArray, r: FloatArray, phase: Phase
    ) -> ControlOutput:
        """Torque for this sample from measured ``q``, ``qd`` and residual ``r`` (n,)."""
        r_ctrl = self._force_lp.update(r)
        if (
            phase is Phase.HYBRID
            and self.hybrid is not None
            and self.task is not None
            and (self._t_switch is not None or self._can_start(r_ctrl, self.task))
        ):
            task = self.task
            if self._t_switch is None:
                self._t_switch, dt = t, 0.0
                self.hybrid.reset(r_ctrl)
            else:  # time stamps k·T_s differ by T_s only to rounding: then use T_s itself
                dt = t - self._t_prev
                if abs(dt - self.period) <= 1e-9 * self.period:
                    dt = self.period
            self._t_prev = t
            s_d, sd_dot = task.s_reference(t, self._t_switch, self.model.n - 1)
            cmd = self.hybrid.update(dt, q, qd, r_ctrl, s_d, sd_dot, task.f_d)
            tau = self.reaction.clip(cmd.tau)  # within the effort limits, as every reaction
            return ControlOutput(tau, self._nan.copy(), cmd.f, cmd.s, s_d)
        self._t_prev = t
        if self._reacting:
            if not self._react_started:
                self.reaction.start(self._react_at, q, qd, r, self._reference)
                self._react_started = True
            tau, q_ref = self.reaction.torque(t, q, qd, r)
            return ControlOutput(tau, q_ref, float(np.linalg.norm(r)), None, None)
        q_ref, qd_ref, qdd_ref = self._reference.sample(t)
        tau = self.ct.update(q, qd, (q_ref, qd_ref, qdd_ref))
        return ControlOutput(tau, q_ref, float(np.linalg.norm(r)), None, None)


@dataclass(frozen=True)
class CollisionRecord:
    """A latched collision: when [s], the joints over the *collision* level at that sample
    and the last of them (eq. 8 at the latch; :attr:`MonitorRecord.link` goes on over the
    contact level while latched); when and why it was recovered (None while latched).
    A latch by a sensor fault has no joints, link 0 and ``fault`` saying what was wrong."""

    t_s: float
    joints: tuple[int, ...]
    link: int
    recovered_s: float | None = None
    recovered_by: str | None = None
    fault: str | None = None


@dataclass(frozen=True)
class MonitorRecord:
    """What one :meth:`CollisionMonitor.step` found (arrays are copies).

    Attributes
    ----------
    t : float — sample time [s]
    r : (n,) — residual after the residual filter [N·m]
    level : (n,) — contact level θ [N·m] (the collision level is ``collision_factor · θ``)
    contact : (n,) bool — ``|r_i| > θ_i`` now (False before the arming delay)
    collision : bool — a collision is latched
    link : int — eq. (8) link of the latched collision (last joint over its contact level
        at some sample since the latch), 0 when none is latched
    phase : Phase — supervisor phase used for this sample's control
    event : ContactEvent or None — the contact event that closed at this sample
    control : ControlOutput or None — when the monitor drives a controller
    fault : str or None — this sample is a sensor fault (what is wrong). Then nothing is
        estimated from it: ``r`` and ``level`` are nan, ``contact`` is all False *and*
        ``collision`` is True (a fault latches, as a collision does: never read a faulty
        sample as "no contact"), and ``control`` repeats the last valid command
    """

    t: float
    r: FloatArray
    level: FloatArray
    contact: np.ndarray
    collision: bool
    link: int
    phase: Phase
    event: ContactEvent | None
    control: ControlOutput | None
    fault: str | None = None

    def command(self) -> ControlOutput:
        """The controller's output; ``RuntimeError`` if there is none: the monitor drives no
        controller, or no valid sample has come yet (a fault from the first sample on)."""
        if self.control is None:
            raise RuntimeError(
                "no torque command: this CollisionMonitor drives no controller"
                if self.fault is None
                else f"no torque command: no valid sample yet ({self.fault})"
            )
        return self.control


class CollisionMonitor:
    """Observer → residual filter → levels → supervisor → controller, one call per sample.

    Parameters
    ----------
    model : RobotModel
    K : float or (n,) — observer gains [1/s], eq. (5)
    levels : ThresholdLevels — the contact level per sample (constant, or state-dependent
        two-level)
    period : float — nominal sample period [s] (residual filter, quasi-static window)
    residual_filter : float — first-order low-pass [s] on the residual before detection and
        control (0 = none)
    arming_delay : float — no contact or collision is flagged for this long after the first
        sample [s] (start-up transients, e.g. a velocity filter settling)
    supervisor : Supervisor, optional — phase machine (without it: FREE, then COLLISION
        from the latch until :meth:`recover`)
    controller : TaskController, optional — then each record carries the torque command
    merge_gap : float — contact events closer than this [s] are one
    limits : SensorLimits, optional — bounds of a physically possible sample (e.g.
        ``SensorLimits.from_urdf_limits`` of the model's limits); without them only
        non-finite values and time stamps that do not increase are sensor faults
    history : int — the most recent events, collisions and faults kept (ring buffers: a
        session of any length runs in bounded memory); :attr:`counts` has every one counted

    A sample that is a sensor fault (:mod:`sensorless.core.faults`) is not integrated: the
    observer, levels and supervisor skip it, the collision latches (a reaction such as a
    controlled stop applies) and the fault is kept in :attr:`faults`. Wrong shapes or types
    of the arguments are programming errors: ``ValueError``.
    """

    def __init__(
        self,
        model: RobotModel,
        K: float | FloatArray,
        levels: ThresholdLevels,
        period: float,
        residual_filter: float = 0.0,
        arming_delay: float = 0.0,
        supervisor: Supervisor | None = None,
        controller: TaskController | None = None,
        merge_gap: float = MERGE_GAP,
        limits: SensorLimits | None = None,
        history: int = HISTORY,
    ) -> None:
        n = model.n
        if isinstance(history, bool) or not isinstance(history, int) or history < 1:
            raise ValueError(f"history must be an integer >= 1, got {history!r}")
        if limits is not None and limits.n != n:
            raise ValueError(f"limits have {limits.n} joints, the model {n}")
        period = check_scalar("period", period, "s")
        if levels.n != n:
            raise ValueError(f"the levels are for {levels.n} joints, the model has {n}")
        for name, part in (("supervisor", supervisor), ("controller", controller)):
            if part is None:
                continue
            part_n = part.n if isinstance(part, Supervisor) else part.model.n
            if part_n != n:
                raise ValueError(f"{name} has {part_n} joints, the model {n}")
            if abs(part.period - period) > 1e-12 * period:
                raise ValueError(f"{name} period is {part.period} s, the monitor's {period} s")
        if controller is not None and controller.task is not None and supervisor is None:
            raise ValueError("a hybrid task needs a supervisor (when to switch)")
        self.model = model
        self.n = n
        self.observer = MomentumObserver(model, K)
        self.levels = levels
        self._collision_level = getattr(levels, "collision_level", None)
        self.period = period
        self.arming_delay = check_scalar("arming_delay", arming_delay, "s", allow_zero=True)
        self._residual_lp = LowPass(
            self.period, check_scalar("residual_filter", residual_filter, "s", allow_zero=True)
        )
        self.supervisor = supervisor
        self.controller = controller
        self.tracker = EventTracker(n, check_scalar("merge_gap", merge_gap, "s", allow_zero=True))
        self._events: deque[ContactEvent] = deque(maxlen=history)
        self._collisions: deque[CollisionRecord] = deque(maxlen=history)
        self.limits = limits
        self._check = FaultCheck(n, limits)
        self._faults: deque[FaultRecord] = deque(maxlen=history)
        self._counts = {"events": 0, "collisions": 0, "faults": 0}
        self._t0: float | None = None
        self._t_last: float | None = None  # the last valid sample
        self._last_control: ControlOutput | None = None
        self._latched = False
        self._link = 0
        self._zeros = np.zeros(n)
        self._nan = np.full(n, math.nan)
        self._false = np.zeros(n, dtype=bool)
        self._abs_r = np.zeros(n)  # work buffers of step: nothing allocated that is not returned
        self._upper = np.zeros(n)
        self._over = np.zeros(n, dtype=bool)
        self._reaction_pending = False  # a fault latched before any valid sample
        claim = getattr(levels, "claim", None)  # only now: every argument is valid
        if claim is not None:  # stateful levels serve one monitor
            claim(self)
        levels.reset()  # levels from an earlier session must not hold their peaks

    # ---------------------------------------------------------------- history
    @property
    def events(self) -> tuple[ContactEvent, ...]:
        """The contact events closed so far (the last ``history``), in order."""
        return tuple(self._events)

    @property
    def collisions(self) -> tuple[CollisionRecord, ...]:
        """The latched collisions so far (the last ``history``), with their recovery (None
        while latched)."""
        return tuple(self._collisions)

    @property
    def last_collision(self) -> CollisionRecord | None:
        """The latest latched collision (None before any): no copy of the history."""
        return self._collisions[-1] if self._collisions else None

    @property
    def faults(self) -> tuple[FaultRecord, ...]:
        """The faulty samples so far (the last ``history``), in order."""
        return tuple(self._faults)

    @property
    def counts(self) -> dict[str, int]:
        """How many events, collisions and faults there were in all (the history keeps the
        last ``history`` of each)."""
        return dict(self._counts)

    # ------------------------------------------------------------------ latch
    @property
    def collision(self) -> bool:
        """Whether a collision is latched."""
        return self._latched

    def recover(self, t: float, reason: str = "recover() called") -> None:
        """Clear the latched collision at ``t`` [s] (recorded with ``reason``) and put the
        supervisor back to FREE, so that phase and latch agree. A reaction the controller
        has applied stays applied (a stopped arm stays stopped: restart the task with
        :meth:`TaskController.restart`)."""
        t = check_time(t)
        if not isinstance(reason, str):
            raise ValueError(f"reason must be a string, got {reason!r}")
        if not self._latched:
            return
        latched_at = self._collisions[-1].t_s
        if math.isfinite(latched_at) and t < latched_at:
            raise ValueError(f"recover at t = {t} s, before the latch at {latched_at} s")
        self._collisions[-1] = replace(self._collisions[-1], recovered_s=t, recovered_by=reason)
        self._latched = False
        self._link = 0
        if self.supervisor is not None and self.supervisor.phase is not Phase.FREE:
            self.supervisor.reset()

    # ------------------------------------------------------------------- step
    def step(
        self, t: float, q: FloatArray, qd: FloatArray, tau_applied: FloatArray
    ) -> MonitorRecord:
        """One sample at time ``t`` [s]: measured ``q`` (n,) [rad], ``qd`` (n,) [rad/s] and
        the torque ``tau_applied`` (n,) [N·m] applied since the previous sample (checked but
        not used at the first sample, which starts the observer with ``r = 0``)."""
        if isinstance(t, bool) or not isinstance(t, int | float | np.floating | np.integer):
            raise ValueError(f"t must be a number [s], got {t!r}")
        q, qd = as_shaped("q", q, self.n), as_shaped("qd", qd, self.n)
        tau_applied = as_shaped("tau_applied", tau_applied, self.n)
        fault = self._check(t, self._t_last, q, qd, tau_applied)
        if fault is not None:
            return self._on_fault(float(t), fault)
        self._t_last = float(t)
        self._start_pending_reaction(t)
        r = self._residual(t, q, qd, tau_applied)  # eq. (5), filtered: a new array
        level = self.levels.step(t, qd, q)
        contact = self._flag(t, r, level)  # over the contact level; self._over: collision
        any_contact, any_over = bool(np.count_nonzero(contact)), bool(np.count_nonzero(self._over))
        self._latch(t, any_over)
        self._isolate(contact, any_contact)  # eq. (8), while latched
        event = self._close_event(t, r, contact, any_contact, any_over)
        phase = self._phase(t, q, qd, any_contact)
        control = None if self.controller is None else self.controller.update(t, q, qd, r, phase)
        self._last_control = control
        return MonitorRecord(
            float(t), r, level.copy(), contact, self._latched, self._link, phase, event, control
        )

    def _start_pending_reaction(self, t: float) -> None:
        """A fault latched before any valid sample: its reaction starts now, with a state."""
        if self._reaction_pending:
            self._reaction_pending = False
            if self.controller is not None and self._latched:
                self.controller.collided(t)

    def _residual(self, t: float, q: FloatArray, qd: FloatArray, tau: FloatArray) -> FloatArray:
        """The filtered residual of this sample (zero at the first, which starts the observer)."""
        if self._t0 is None:
            self._t0 = float(t)
            self.observer.reset(t, q, qd)
            self._residual_lp.reset(self._zeros)
            return self._zeros.copy()
        return self._residual_lp.update(self.observer.step(t, q, qd, tau)).copy()

    def _flag(self, t: float, r: FloatArray, level: FloatArray) -> np.ndarray:
        """``|r| > level`` (n,) bool, a new array (returned in the record); the collision
        flags go to ``self._over``. Nothing is flagged during the arming delay."""
        assert self._t0 is not None
        if t - self._t0 < self.arming_delay:
            self._over[:] = False
            return np.zeros(self.n, dtype=bool)
        abs_r = np.abs(r, out=self._abs_r)
        contact = abs_r > level
        if self._collision_level is not None:  # its own upper level (CollisionBehavior)
            np.greater(abs_r, self._collision_level(level), out=self._over)
        elif self.levels.collision_factor == 1.0:
            self._over[:] = contact
        else:
            np.multiply(level, self.levels.collision_factor, out=self._upper)
            np.greater(abs_r, self._upper, out=self._over)
        return contact

    def _latch(self, t: float, any_over: bool) -> None:
        """A collision latches at the first sample over the collision level."""
        if any_over and not self._latched:
            self._latched = True
            joints = tuple(int(j) + 1 for j in np.flatnonzero(self._over))
            self._link = 0
            self._collisions.append(CollisionRecord(float(t), joints, joints[-1]))
            self._counts["collisions"] += 1
            if self.controller is not None:
                self.controller.collided(t)

    def _isolate(self, contact: np.ndarray, any_contact: bool) -> None:
        """Eq. (8) while latched: the last joint over its contact level, the largest seen."""
        if self._latched and any_contact:
            last = self.n - int(contact[::-1].argmax())
            if last > self._link:
                self._link = last

    def _close_event(
        self, t: float, r: FloatArray, contact: np.ndarray, any_contact: bool, any_over: bool
    ) -> ContactEvent | None:
        event = self.tracker.update(t, r, contact, any_contact, any_over)
        if event is not None:
            self._events.append(event)
            self._counts["events"] += 1
        return event

    def _phase(self, t: float, q: FloatArray, qd: FloatArray, any_contact: bool) -> Phase:
        if self.supervisor is None:
            return Phase.COLLISION if self._latched else Phase.FREE
        phase = self.supervisor.update(t, q, qd, self._latched, any_contact)
        if self.supervisor.cleared:
            self.recover(t, "supervisor: quasi-static with no residual over its level")
        return phase

    def _on_fault(self, t: float, message: str) -> MonitorRecord:
        """A faulty sample: kept, latched, nothing estimated (see :class:`MonitorRecord`)."""
        self._faults.append(FaultRecord(t, message))
        self._counts["faults"] += 1
        if not self._latched:
            self._latched = True
            self._link = 0
            self._collisions.append(CollisionRecord(t, (), 0, fault=message))
            self._counts["collisions"] += 1
            if self.controller is not None and self._t_last is not None:
                t_react = t if math.isfinite(t) and t > self._t_last else self._t_last
                self.controller.collided(t_react)
            elif self.controller is not None:
                self._reaction_pending = True
        phase = self.supervisor.phase if self.supervisor is not None else Phase.COLLISION
        return MonitorRecord(
            t,
            self._nan.copy(),
            self._nan.copy(),
            self._false.copy(),
            True,
            self._link,
            phase,
            None,
            self._last_control,
            message,
        )

    def finish(self) -> ContactEvent | None:
        """End of a log or session: close the open contact event (also kept in :attr:`events`)."""
        event = self.tracker.flush()
        if event is not None:
            self._events.append(event)
            self._counts["events"] += 1
        return event
