"""Sensor faults: samples no physical motion of the arm can produce.

A non-finite value, a joint beyond its position limits, a velocity or a torque beyond what
the drives can reach, a time stamp that does not increase: such a sample says nothing about
contact. Reading it as one (or, worse, as *no* contact) is a silent wrong result, so it is
reported as a fault instead — by :class:`~sensorless.core.monitor.CollisionMonitor` per
sample (the sample is not integrated, the monitor latches) and over a log by
:func:`fault_mask` (the offline analysis reports the rows and skips them).

The bounds are the URDF's limits widened by a factor (a drive briefly exceeds its rated
effort; an encoder reads a little past a soft limit): a glitch of a current sensor (1e6 A in
one cell) or an encoder wrap is orders of magnitude outside them, real motion is not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sensorless.core.model import FloatArray

HUGE = 1e100
"""Whatever the unit, no sensor reads beyond this, and the dynamics' products of such values
(``C(q, q̇) q̇`` is quadratic) would overflow: a value beyond it is a fault, limits or not."""


MIN_STEP = 1e-6
"""Shortest plausible step between two samples [s] (a 1 MHz loop); a shorter one is a corrupt
time stamp, and differences over it (q̈ of the thresholds) would overflow."""


class SensorFault(ValueError):
    """A sample that cannot come from the arm (see module docstring); the message names the
    signal, the joint (1-based), the value and the bound."""


@dataclass(frozen=True)
class FaultRecord:
    """A faulty sample: its time stamp ``t_s`` [s] (as given, may be nan) and what is wrong."""

    t_s: float
    message: str


@dataclass(frozen=True)
class SensorLimits:
    """Bounds of physically possible samples, each ``(n,)``; ``inf`` where unknown.

    Attributes
    ----------
    q_min, q_max : joint positions [rad]
    qd_max : ``|q̇|`` [rad/s]
    tau_max : ``|τ|`` [N·m]
    """

    q_min: FloatArray
    q_max: FloatArray
    qd_max: FloatArray
    tau_max: FloatArray

    def __post_init__(self) -> None:
        n = np.shape(self.q_min)
        for name in ("q_max", "qd_max", "tau_max"):
            if np.shape(getattr(self, name)) != n:
                raise ValueError(f"SensorLimits.{name} must have shape {n} like q_min")
        for name in ("qd_max", "tau_max"):
            if not np.all(np.asarray(getattr(self, name)) > 0):
                raise ValueError(f"SensorLimits.{name} must be > 0 in every entry")
        if not np.all(np.asarray(self.q_max) > np.asarray(self.q_min)):
            raise ValueError("SensorLimits.q_max must be > q_min in every entry")

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(np.shape(self.q_min)[0])

    @classmethod
    def from_urdf_limits(
        cls,
        position: tuple[FloatArray, FloatArray],
        velocity: FloatArray,
        effort: FloatArray,
        position_margin: float = 0.1,
        velocity_factor: float = 1.5,
        effort_factor: float = 2.0,
    ) -> SensorLimits:
        """Bounds from a URDF's limits (as :class:`~sensorless.core.pinocchio_model.
        PinocchioModel` gives them, ``inf`` where none): positions widened by
        ``position_margin`` [rad], velocities and efforts multiplied by their factors."""
        lo, hi = (np.asarray(v, dtype=float) for v in position)
        return cls(
            q_min=lo - position_margin,
            q_max=hi + position_margin,
            qd_max=velocity_factor * np.asarray(velocity, dtype=float),
            tau_max=effort_factor * np.asarray(effort, dtype=float),
        )

    def mask(self, q: FloatArray, qd: FloatArray, tau: FloatArray) -> np.ndarray:
        """Per sample of a log, whether any bound is violated or a value is not finite:
        ``(N,)`` bool from ``q``, ``qd``, ``tau`` ``(N, n)``."""
        with np.errstate(invalid="ignore"):
            bad = ~((q >= self.q_min) & (q <= self.q_max))
            bad |= ~(np.abs(qd) <= self.qd_max)
            bad |= ~(np.abs(tau) <= self.tau_max)
        return np.asarray(np.any(bad, axis=1))


def value_fault(
    q: FloatArray, qd: FloatArray, tau: FloatArray, limits: SensorLimits | None
) -> str | None:
    """What is wrong with the values of one sample (``q``, ``qd``, ``tau`` (n,) [rad, rad/s,
    N·m]), or None: the first value not finite or beyond :data:`HUGE`, then the first bound
    of ``limits`` violated, naming the signal, the joint (1-based), the value and the bound.
    The one description of a faulty value, for the monitor and for logs alike."""
    for name, arr in (("q", q), ("qd", qd), ("tau", tau)):
        if not np.abs(arr).max() <= HUGE:  # also catches nan and ±inf
            j = int(np.flatnonzero(~(np.abs(arr) <= HUGE))[0])
            if math.isfinite(arr[j]):
                return f"{name}[{j + 1}] = {arr[j]} is beyond ±{HUGE:g}: no sensor reads that"
            return f"{name}[{j + 1}] = {arr[j]} is not finite"
    if limits is None:
        return None
    for j in range(len(q)):
        if not limits.q_min[j] <= q[j] <= limits.q_max[j]:
            return (
                f"q[{j + 1}] = {q[j]:.6g} rad is outside [{limits.q_min[j]:.6g},"
                f" {limits.q_max[j]:.6g}] (position limits, widened)"
            )
    for name, arr, bound, unit in (
        ("qd", qd, limits.qd_max, "rad/s"),
        ("tau", tau, limits.tau_max, "N·m"),
    ):
        for j in range(len(arr)):
            if not abs(arr[j]) <= bound[j]:
                return (
                    f"{name}[{j + 1}] = {arr[j]:.6g} {unit} exceeds ±{bound[j]:.6g}"
                    " (URDF limit, widened): no drive can do that"
                )
    return None


def sample_fault(
    t: float,
    t_prev: float | None,
    q: FloatArray,
    qd: FloatArray,
    tau: FloatArray,
    limits: SensorLimits | None,
) -> str | None:
    """Why one sample is a sensor fault, or None: a time stamp not finite or not after the
    previous valid one ``t_prev`` by :data:`MIN_STEP`, a value not finite or beyond
    :data:`HUGE`, a bound of ``limits`` violated.
    ``q``, ``qd``, ``tau`` (n,) float64 arrays of the right shape (the caller checked)."""
    if not math.isfinite(t):
        return f"t = {t!r} s is not finite"
    if t_prev is not None and not t - t_prev >= MIN_STEP:
        if t > t_prev:
            return (
                f"t = {t!r} s is only {t - t_prev:.3g} s after the previous sample: below"
                f" {MIN_STEP:g} s no loop samples (a corrupt or duplicated time stamp)"
            )
        return f"t = {t!r} s does not follow the previous sample's {t_prev!r} s"
    return value_fault(q, qd, tau, limits)


class FaultCheck:
    """:func:`sample_fault` for a per-sample loop: the healthy case costs one copy into a
    buffer and two comparisons with precomputed bounds (``n`` joints, optional ``limits``;
    nan compares false, so it fails them too); a failing sample is then described by
    :func:`sample_fault` itself, so both always agree."""

    def __init__(self, n: int, limits: SensorLimits | None = None) -> None:
        if limits is not None and limits.n != n:
            raise ValueError(f"limits have {limits.n} joints, expected {n}")
        self.n, self.limits = n, limits
        self._buf = np.empty(3 * n)
        huge = np.full(n, HUGE)
        if limits is None:
            lo, hi = -np.tile(huge, 3), np.tile(huge, 3)
        else:
            lo = np.concatenate([limits.q_min, -limits.qd_max, -limits.tau_max])
            hi = np.concatenate([limits.q_max, limits.qd_max, limits.tau_max])
        self._lo = np.maximum(lo, -HUGE)
        self._hi = np.minimum(hi, HUGE)

    def __call__(
        self, t: float, t_prev: float | None, q: FloatArray, qd: FloatArray, tau: FloatArray
    ) -> str | None:
        """Why the sample is a fault, or None (arguments as :func:`sample_fault`)."""
        n, buf = self.n, self._buf
        buf[:n], buf[n : 2 * n], buf[2 * n :] = q, qd, tau
        healthy = (
            (buf >= self._lo).all()
            and (buf <= self._hi).all()
            and math.isfinite(t)
            and (t_prev is None or t - t_prev >= MIN_STEP)
        )
        return None if healthy else sample_fault(t, t_prev, q, qd, tau, self.limits)


def log_faults(
    t: FloatArray, q: FloatArray, qd: FloatArray, tau: FloatArray, limits: SensorLimits | None
) -> list[tuple[int, str]]:
    """The faulty samples of a log, ``[(index, what is wrong), …]`` in order: values not
    finite or beyond :data:`HUGE`, bounds of ``limits`` violated, and isolated encoder jumps —
    a ``q_k`` that leaves both neighbours by more than ``qd_max Δt`` while they agree with
    each other (no motion goes there and back in one step; a real jump is not isolated).
    ``t`` (N,) [s]; ``q``, ``qd``, ``tau`` (N, n) [rad, rad/s, N·m]."""
    bad = np.any(~(np.abs(q) <= HUGE) | ~(np.abs(qd) <= HUGE) | ~(np.abs(tau) <= HUGE), axis=1)
    if limits is not None:
        bad |= limits.mask(q, qd, tau)
    jumps = np.zeros(len(t), dtype=bool)
    if limits is not None and len(t) >= 3 and np.isfinite(limits.qd_max).any():
        dt = np.diff(t)[:, None]
        reach = limits.qd_max * dt  # (N-1, n): farthest a joint can go in one step
        with np.errstate(invalid="ignore"):
            step = np.abs(np.diff(q, axis=0))
            away = step > reach
            across = np.abs(q[2:] - q[:-2]) <= reach[:-1] + reach[1:]
            jumps[1:-1] = np.any(away[:-1] & away[1:] & across, axis=1)
    rows: list[tuple[int, str]] = []
    for k in (int(i) for i in np.flatnonzero(bad | jumps)):
        found = value_fault(q[k], qd[k], tau[k], limits) if bad[k] else None
        if found is not None:
            message = found
        else:
            j = int(np.argmax(np.abs(q[k] - 0.5 * (q[k - 1] + q[k + 1]))))
            message = (
                f"q[{j + 1}] = {q[k, j]:.6g} rad jumps from {q[k - 1, j]:.6g} and back to"
                f" {q[k + 1, j]:.6g} within one step: faster than ±{limits.qd_max[j]:.6g}"
                " rad/s (velocity limit, widened), an encoder glitch"
                if limits is not None
                else "encoder jump"
            )
        rows.append((k, message))
    return rows
