"""Collision thresholds per sample and isolation of the collided link (eq. 8).

A threshold model here gives *levels*, not detections: each sample the lower (contact)
level ``θ`` (n,) [N·m]; the upper (collision) level is ``collision_factor · θ``, or, for
levels with a ``collision_level(θ)`` method, what that returns.
:class:`~sensorless.core.monitor.CollisionMonitor` compares the residual with both, arms,
latches and isolates. Three models share the :class:`ThresholdLevels` protocol: constant
per-joint thresholds (:class:`ConstantLevels`, the paper's), the state-dependent two-level
thresholds of real arms (:class:`~sensorless.core.thresholds.StateLevels`) and
libfranka's lower/upper thresholds per phase (:class:`CollisionBehavior`).
"""

from __future__ import annotations

import collections
import math
from typing import Protocol

import numpy as np

from sensorless.core.faults import SensorFault, sample_fault
from sensorless.core.model import FloatArray, as_shaped, check_positive_vector


class ThresholdLevels(Protocol):
    """Threshold model: ``n`` joints, ``collision_factor`` (upper / lower level, >= 1)."""

    @property
    def n(self) -> int: ...

    @property
    def collision_factor(self) -> float: ...

    def reset(self) -> None:
        """Forget the history (peak holds, previous sample)."""
        ...

    def level(self, t: float, qd: FloatArray, q: FloatArray | None = None) -> FloatArray:
        """Lower (contact) level ``(n,)`` [N·m] at time ``t`` [s] with measured velocity
        ``qd`` (n,) [rad/s] and position ``q`` (n,) [rad] (a load-dependent level needs it):
        wrong shapes raise ``ValueError``, a sensor fault (non-finite
        values, a time stamp that does not increase) raises
        :class:`~sensorless.core.faults.SensorFault` and leaves the state as it was. The
        caller must not modify the result."""
        ...

    def step(self, t: float, qd: FloatArray, q: FloatArray | None = None) -> FloatArray:
        """:meth:`level` for a sample the caller has already checked (float64 ``(n,)``
        arrays, no fault), as :class:`~sensorless.core.monitor.CollisionMonitor` does."""
        ...


def isolate_link(r: FloatArray, thresholds: FloatArray) -> int:
    """eq. (8): the collided link is the last joint whose residual exceeds its threshold.

    Parameters
    ----------
    r : (n,) ndarray — residual [N·m]
    thresholds : (n,) ndarray — per-joint thresholds [N·m], ``> 0``

    Returns
    -------
    int — link index ``k`` in ``1..n`` (1-based, as in the paper), or ``0`` if no residual
    exceeds its threshold.
    """
    r = np.asarray(r, dtype=float)
    thresholds = np.asarray(thresholds, dtype=float)
    if r.ndim != 1 or thresholds.shape != r.shape:
        raise ValueError(
            f"r and thresholds must both have shape (n,), got {r.shape} and {thresholds.shape}"
        )
    if not np.isfinite(r).all():
        raise ValueError(f"r must be finite, got {r.tolist()} (a faulty sample: skip it)")
    if not (thresholds > 0).all():
        raise ValueError(f"thresholds must be > 0, got {thresholds.tolist()}")
    over = np.flatnonzero(np.abs(r) > thresholds)
    return int(over[-1]) + 1 if over.size else 0


class ConstantLevels:
    """Constant per-joint thresholds (the paper's: 0.02 N·m on every residual).

    Parameters
    ----------
    thresholds : float or (n,) array_like — lower (contact) level ``θ`` [N·m], ``> 0``
    n : int — number of joints
    collision_factor : float — upper level / lower level, ``>= 1`` (1: one level, every
        contact is a collision, as in the paper)
    """

    def __init__(
        self, thresholds: float | FloatArray, n: int, collision_factor: float = 1.0
    ) -> None:
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ValueError(f"n must be an integer >= 1 (joints), got {n!r}")
        self.thresholds = check_positive_vector("thresholds", thresholds, n).copy()
        self.thresholds.flags.writeable = False  # our own copy, handed out read-only
        if not (math.isfinite(collision_factor) and collision_factor >= 1.0):
            raise ValueError(f"collision_factor must be finite and >= 1, got {collision_factor!r}")
        self._n = n
        self._factor = float(collision_factor)
        self._zero = np.zeros(n)

    @property
    def n(self) -> int:
        """Number of joints."""
        return self._n

    @property
    def collision_factor(self) -> float:
        """Upper level / lower level."""
        return self._factor

    def reset(self) -> None:
        """Nothing to forget: the levels are constant."""

    def level(self, t: float, qd: FloatArray, q: FloatArray | None = None) -> FloatArray:
        """The constant lower level ``(n,)`` [N·m] (read-only); a sensor fault raises
        :class:`~sensorless.core.faults.SensorFault` (see :class:`ThresholdLevels`)."""
        fault = sample_fault(t, None, self._zero, as_shaped("qd", qd, self._n), self._zero, None)
        if fault is not None:
            raise SensorFault(fault)
        return self.thresholds

    def step(self, t: float, qd: FloatArray, q: FloatArray | None = None) -> FloatArray:
        """The constant lower level, for a checked sample."""
        return self.thresholds


class CollisionBehavior:
    """libfranka's collision behaviour (``Robot::setCollisionBehavior``): per joint, a lower
    and an upper torque threshold [N·m] for the acceleration phase and for the nominal
    phase. ``|r_i|`` above the lower one is *contact* (clears by itself), above the upper one
    *collision* (latched by :class:`~sensorless.core.monitor.CollisionMonitor` until
    ``recover()``, and the reaction starts).

    The acceleration phase is where the arm accelerates: ``‖q̈‖ > acceleration_threshold``
    [rad/s²], ``q̈`` the backward difference of the measured ``q̇`` over the actual step (the
    model errors, and with them the residual in free motion, grow with the acceleration).
    libfranka takes the phase from the commanded motion; the levels see only the measured
    one, in which an impact's own deceleration would switch to the (higher) acceleration
    levels and judge the collision by them. So the phase of a sample is the one measured
    ``phase_delay`` samples earlier: a collision is judged by the phase the arm was in
    before it (a hit whose residual stays between the two upper levels for longer than the
    delay is then judged by the acceleration ones).

    Parameters
    ----------
    lower_acceleration, upper_acceleration, lower_nominal, upper_nominal : float or (n,)
        thresholds [N·m], > 0, each lower <= its upper (else ``ValueError`` naming them)
    n : int — joints;  acceleration_threshold : float [rad/s²], > 0
    phase_delay : int — samples, >= 1
    """

    def __init__(
        self,
        lower_acceleration: float | FloatArray,
        upper_acceleration: float | FloatArray,
        lower_nominal: float | FloatArray,
        upper_nominal: float | FloatArray,
        n: int,
        acceleration_threshold: float = 1.0,
        phase_delay: int = 20,
    ) -> None:
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ValueError(f"n must be an integer >= 1 (joints), got {n!r}")
        if isinstance(phase_delay, bool) or not isinstance(phase_delay, int) or phase_delay < 1:
            raise ValueError(f"phase_delay must be an integer >= 1 (samples), got {phase_delay!r}")
        self._n = n
        self.phase_delay = phase_delay
        self._flags: collections.deque[bool] = collections.deque(maxlen=phase_delay + 1)
        lo_a = check_positive_vector("lower_acceleration", lower_acceleration, n)
        up_a = check_positive_vector("upper_acceleration", upper_acceleration, n)
        lo_n = check_positive_vector("lower_nominal", lower_nominal, n)
        up_n = check_positive_vector("upper_nominal", upper_nominal, n)
        for phase, lo, up in (("nominal", lo_n, up_n), ("acceleration", lo_a, up_a)):
            bad = np.flatnonzero(lo > up)
            if bad.size:
                j = int(bad[0])
                raise ValueError(
                    f"lower_{phase}[{j}] = {float(lo[j])!r} N·m exceeds upper_{phase}[{j}] ="
                    f" {float(up[j])!r} N·m: the contact level must not exceed the collision level"
                )
        if not (math.isfinite(acceleration_threshold) and acceleration_threshold > 0):
            raise ValueError(
                f"acceleration_threshold must be finite and > 0 rad/s², got"
                f" {acceleration_threshold!r}"
            )
        self.lower = {"acceleration": lo_a, "nominal": lo_n}
        self.upper = {"acceleration": up_a, "nominal": up_n}
        for arr in (*self.lower.values(), *self.upper.values()):
            arr.flags.writeable = False
        self.acceleration_threshold = float(acceleration_threshold)
        self.phase = "nominal"
        self._prev: tuple[float, FloatArray] | None = None
        self._zero = np.zeros(n)

    @property
    def n(self) -> int:
        """Number of joints."""
        return self._n

    @property
    def collision_factor(self) -> float:
        """The largest upper / lower ratio (informative: :meth:`collision_level` gives the
        upper level joint by joint)."""
        return float(max(np.max(self.upper[p] / self.lower[p]) for p in self.lower))

    def reset(self) -> None:
        """Forget the previous samples (the phase starts nominal)."""
        self._prev = None
        self._flags.clear()
        self.phase = "nominal"

    def level(self, t: float, qd: FloatArray, q: FloatArray | None = None) -> FloatArray:
        """The lower (contact) level ``(n,)`` [N·m] of this sample's phase; a sensor fault
        raises :class:`~sensorless.core.faults.SensorFault` and keeps the state."""
        qd = as_shaped("qd", qd, self._n)
        prev_t = self._prev[0] if self._prev is not None else None
        fault = sample_fault(t, prev_t, self._zero, qd, self._zero, None)
        if fault is not None:
            raise SensorFault(fault)
        return self.step(t, qd, q)

    def step(self, t: float, qd: FloatArray, q: FloatArray | None = None) -> FloatArray:
        """:meth:`level` for a checked sample."""
        accelerating = False
        if self._prev is not None:
            t_prev, qd_prev = self._prev
            qdd = (qd - qd_prev) / (t - t_prev)
            accelerating = float(np.sqrt(qdd.dot(qdd))) > self.acceleration_threshold
        self._flags.append(accelerating)
        # the phase measured phase_delay samples ago (class docstring); nominal before that
        full = len(self._flags) == self._flags.maxlen
        self.phase = "acceleration" if full and self._flags[0] else "nominal"
        self._prev = (float(t), np.array(qd, dtype=float))
        return self.lower[self.phase]

    def collision_level(self, level: FloatArray) -> FloatArray:
        """The upper (collision) level ``(n,)`` [N·m] of the phase :meth:`step` was in."""
        return self.upper[self.phase]
