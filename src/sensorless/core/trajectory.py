"""Joint references for free motion: a set point, a quintic move and a controlled stop.

Each reference gives ``(q_d, q̇_d, q̈_d)``, each ``(n,)`` [rad, rad/s, rad/s²], at time
``t`` [s], for :class:`~sensorless.core.control.ComputedTorqueController`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from sensorless.core.model import FloatArray, check_scalar, check_vector

Reference = tuple[FloatArray, FloatArray, FloatArray]


class JointReference(Protocol):
    """Anything that gives ``(q_d, q̇_d, q̈_d)`` at time ``t`` [s]."""

    def sample(self, t: float) -> Reference: ...


def quintic(t: float, t0: float, T: float) -> tuple[float, float, float]:
    """Normalized quintic ``s, ṡ [1/s], s̈ [1/s²]`` at ``t`` [s] for a move from ``t0`` of
    length ``T`` [s]: ``s = 10u³ − 15u⁴ + 6u⁵``, ``u = (t − t0)/T`` clipped to [0, 1]."""
    u = min(max((t - t0) / T, 0.0), 1.0)
    s = u**3 * (10.0 - 15.0 * u + 6.0 * u**2)
    sd = 30.0 * u**2 * (1.0 - u) ** 2 / T
    sdd = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / T**2
    return s, sd, sdd


@dataclass(frozen=True)
class PathPoint:
    """Path parameter ``s`` [-], its rate ``ṡ`` [1/s] and acceleration ``s̈`` [1/s²]."""

    s: float
    sd: float
    sdd: float


@dataclass(frozen=True)
class StraightPath:
    """``q_d = q0 + s(t) (q_goal − q0)`` with the quintic ``s`` from ``t_start`` [s] over
    ``move_time`` [s]; ``move_time = 0`` is a set point: ``q_d = q_goal`` at every ``t``
    (the paper's regulation to ``q_d``). ``q0``, ``q_goal`` (n,) [rad]."""

    q0: FloatArray
    q_goal: FloatArray
    t_start: float = 0.0
    move_time: float = 0.0
    _dq: FloatArray = field(init=False, repr=False, compare=False)
    _zero: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n = np.asarray(self.q_goal).size
        for name in ("q0", "q_goal"):  # own read-only copies: the caller's arrays may change
            arr = check_vector(name, getattr(self, name), n).copy()
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)
        check_scalar("t_start", self.t_start, "s", allow_zero=True)
        check_scalar("move_time", self.move_time, "s", allow_zero=True)
        object.__setattr__(self, "_dq", self.q_goal - self.q0)
        object.__setattr__(self, "_zero", np.zeros(n))

    def point(self, t: float) -> PathPoint:
        """Path parameter at ``t`` [s] (``s = 1`` throughout for a set point)."""
        if self.move_time == 0.0:
            return PathPoint(1.0, 0.0, 0.0)
        return PathPoint(*quintic(t, self.t_start, self.move_time))

    def at(self, p: PathPoint) -> Reference:
        """Joint reference at path point ``p``."""
        if self.move_time == 0.0:
            return self.q_goal.copy(), self._zero.copy(), self._zero.copy()
        return self.q0 + p.s * self._dq, p.sd * self._dq, p.sdd * self._dq

    def sample(self, t: float) -> Reference:
        """``(q_d, q̇_d, q̈_d)`` at ``t`` [s]."""
        return self.at(self.point(t))


@dataclass(frozen=True)
class ControlledStop:
    """Stop along ``path`` from time ``t_stop`` [s]: constant path deceleration to rest in
    ``stop_time`` [s] (IEC 60204-1 stop category 1/2 along the path, as industrial arms
    brake); the arm travels ``ṡ(t_stop) · stop_time / 2`` of path after ``t_stop``. A stop
    never runs past the end of the path: if that distance exceeds what is left, the stop is
    shortened to ``2 (1 − s) / ṡ`` (a harder deceleration that ends at the goal)."""

    path: StraightPath
    t_stop: float
    stop_time: float
    _start: PathPoint = field(init=False, repr=False, compare=False)
    _T: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        check_scalar("stop_time", self.stop_time, "s")
        start = self.path.point(self.t_stop)
        object.__setattr__(self, "_start", start)
        T = self.stop_time
        if start.sd > 0.0 and start.sd * T / 2.0 > 1.0 - start.s:
            T = 2.0 * (1.0 - start.s) / start.sd
        object.__setattr__(self, "_T", T)

    @property
    def duration(self) -> float:
        """The stop's actual duration [s] (``stop_time`` or shorter, see above)."""
        return self._T

    @property
    def rest(self) -> PathPoint:
        """Where the stop comes to rest on the path: ``s = s(t_stop) + ṡ(t_stop) T / 2``."""
        return PathPoint(self._start.s + 0.5 * self._start.sd * self._T, 0.0, 0.0)

    def sample(self, t: float) -> Reference:
        """``(q_d, q̇_d, q̈_d)`` at ``t`` [s] (``t >= t_stop``)."""
        s_b, sd_b, T = self._start.s, self._start.sd, self._T
        if T == 0.0:  # stopped at the goal already
            return self.path.at(PathPoint(s_b, 0.0, 0.0))
        u = min(t - self.t_stop, T)
        s = s_b + sd_b * (u - 0.5 * u * u / T)
        sd = sd_b * (1.0 - u / T)
        sdd = -sd_b / T if t - self.t_stop < T else 0.0
        return self.path.at(PathPoint(s, sd, sdd))
