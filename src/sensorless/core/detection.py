"""Collision thresholds per sample and isolation of the collided link (eq. 8).

A detector here is a *threshold model*: each sample it gives the lower (contact) level
``θ`` (n,) [N·m]; the upper (collision) level is ``collision_factor · θ``.
:class:`~sensorless.core.monitor.CollisionMonitor` compares the residual with both, arms,
latches and isolates. Two models share the :class:`Detector` protocol: constant per-joint
thresholds (:class:`ThresholdDetector`, the paper's) and the state-dependent two-level
thresholds of real arms (:class:`~sensorless.core.thresholds.TwoLevelDetector`).
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from sensorless.core.faults import SensorFault, sample_fault
from sensorless.core.model import FloatArray, as_shaped, check_positive_vector


class Detector(Protocol):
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
    over = np.flatnonzero(np.abs(r) > thresholds)
    return int(over[-1]) + 1 if over.size else 0


class ThresholdDetector:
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
        :class:`~sensorless.core.faults.SensorFault` (see :class:`Detector`)."""
        fault = sample_fault(t, None, self._zero, as_shaped("qd", qd, self._n), self._zero, None)
        if fault is not None:
            raise SensorFault(fault)
        return self.thresholds

    def step(self, t: float, qd: FloatArray, q: FloatArray | None = None) -> FloatArray:
        """The constant lower level, for a checked sample."""
        return self.thresholds
