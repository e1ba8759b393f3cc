"""Per-sample filters with explicit state: a first-order low-pass and a sliding maximum.

Their work per sample does not grow with the time constant or the window length (the sliding
maximum's is amortized: one pass over the window every window samples), so they can sit in a
1 kHz loop (scipy.signal's explicit filter state ``zi → zf``, made a class).
"""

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
        if self.beta == 0.0:  # tau = 0: y = x exactly (0·y + 1·x), three array operations saved
            self.y = np.array(x, dtype=float)
        else:
            self.y = self.beta * self.y + (1.0 - self.beta) * x
        return self.y


class SlidingMax:
    """Elementwise maximum over the last ``window`` samples (the current one included).

    The van Herk / Gil-Werman scheme: samples are grouped in blocks of ``window``; the
    maximum over the window ending at position ``i`` of the current block is the larger of
    the running maximum of the current block up to ``i`` and the suffix maximum of the
    previous block from ``i + 1``. The suffix maxima of a block are computed once, when it is
    complete, so the work per sample is constant (amortized: one pass of ``window`` every
    ``window`` samples) and no array is rebuilt per sample. Before ``window`` samples have
    arrived the maximum is over those that have, as :func:`running_max` gives over a log.

    Parameters
    ----------
    window : int — number of samples, >= 1
    shape : tuple of int — shape of one sample
    """

    def __init__(self, window: int, shape: tuple[int, ...]) -> None:
        if isinstance(window, bool) or not isinstance(window, int) or window < 1:
            raise ValueError(f"window must be an integer >= 1 samples, got {window!r}")
        self.window = window
        self.shape = tuple(shape)
        self._block = np.empty((window, *self.shape))
        self._suffix = np.full((window, *self.shape), -np.inf)
        self._prefix = np.full(self.shape, -np.inf)
        self._pos = 0

    def reset(self) -> None:
        """Forget every sample."""
        self._suffix.fill(-np.inf)
        self._prefix.fill(-np.inf)
        self._pos = 0

    def update(self, x: FloatArray) -> FloatArray:
        """Push sample ``x`` (``shape``) and return the maximum over the window (a fresh array)."""
        w = self.window
        if self._pos == w:  # block complete: its suffix maxima serve the next ``w`` samples
            np.maximum.accumulate(self._block[::-1], axis=0, out=self._suffix[::-1])
            self._prefix.fill(-np.inf)
            self._pos = 0
        i = self._pos
        self._block[i] = x
        np.maximum(self._prefix, x, out=self._prefix)
        self._pos = i + 1
        if i + 1 < w:
            return np.maximum(self._prefix, self._suffix[i + 1])
        return self._prefix.copy()
