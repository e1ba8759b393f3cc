"""Collision detection by per-joint thresholds and isolation of the collided link (eq. 8)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sensorless.core.model import FloatArray, as_vector, check_positive_vector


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


@dataclass(frozen=True)
class Detection:
    """Result of one detector sample.

    Attributes
    ----------
    collided : bool — some ``|r_i|`` exceeds its threshold and the detector is armed
    link : int — eq. (8) isolated link (1-based), 0 when not collided
    exceeded : (n,) bool ndarray — which joints exceed their threshold (armed or not)
    """

    collided: bool
    link: int
    exceeded: np.ndarray


class ThresholdDetector:
    """Per-joint constant thresholds with an optional arming delay.

    Parameters
    ----------
    thresholds : float or (n,) array_like — ``|r_i|`` thresholds [N·m], ``> 0``
    n : int — number of joints
    arming_delay : float — detections are suppressed for this long after ``reset`` [s],
        ``>= 0``; covers the observer's start-up transient (e.g. a velocity filter settling).
    """

    def __init__(self, thresholds: float | FloatArray, n: int, arming_delay: float = 0.0) -> None:
        self.thresholds = check_positive_vector("thresholds", thresholds, n)
        if not (math.isfinite(arming_delay) and arming_delay >= 0.0):
            raise ValueError(f"arming_delay must be finite and >= 0 s, got {arming_delay!r}")
        self.n = n
        self.arming_delay = float(arming_delay)
        self._t0: float | None = None

    def reset(self, t: float) -> None:
        """Start the arming clock at time ``t`` [s]."""
        self._t0 = float(t)

    def update(self, t: float, r: FloatArray) -> Detection:
        """Classify residual ``r`` (n,) [N·m] at time ``t`` [s]."""
        if self._t0 is None:
            raise RuntimeError("ThresholdDetector.update called before reset(t)")
        r = as_vector("r", r, self.n)
        exceeded = np.abs(r) > self.thresholds
        armed = t - self._t0 >= self.arming_delay
        if armed and exceeded.any():
            return Detection(True, int(np.flatnonzero(exceeded)[-1]) + 1, exceeded)
        return Detection(False, 0, exceeded)
