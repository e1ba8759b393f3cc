"""First-order low-pass filter with explicit state (scipy.signal style ``zi → zf`` made a class)."""

from __future__ import annotations

import math

import numpy as np

from sensorless.core.model import FloatArray


class LowPass:
    """``y_k = β y_{k−1} + (1 − β) x_k``, ``β = exp(−T_s / τ)``: the exact discretization of
    ``1 / (τ s + 1)`` for an input held over each sample; ``tau = 0`` passes ``x`` through.

    Parameters
    ----------
    period : float — sample period ``T_s`` [s], > 0
    tau : float — time constant ``τ`` [s], >= 0
    """

    def __init__(self, period: float, tau: float) -> None:
        if not (math.isfinite(period) and period > 0):
            raise ValueError(f"period must be > 0 s, got {period!r}")
        if not (math.isfinite(tau) and tau >= 0):
            raise ValueError(f"tau must be >= 0 s, got {tau!r}")
        self.period = float(period)
        self.tau = float(tau)
        self.beta = math.exp(-period / tau) if tau > 0 else 0.0
        self.y: FloatArray | None = None

    def reset(self, y0: FloatArray) -> None:
        """Set the output state to ``y0`` (any shape; the input must match it)."""
        self.y = np.array(y0, dtype=float)

    def update(self, x: FloatArray) -> FloatArray:
        """Filter one sample ``x``; returns the new output (a fresh array)."""
        if self.y is None:
            raise RuntimeError("LowPass.update called before reset(y0)")
        self.y = self.beta * self.y + (1.0 - self.beta) * x
        return self.y
