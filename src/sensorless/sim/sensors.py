"""Joint sensors: quantizing encoders and velocity by finite differences.

Both are seedable through an explicit ``numpy.random.Generator``; there is no global state.
"""

from __future__ import annotations

import numpy as np

from sensorless.core.filters import LowPass
from sensorless.core.model import FloatArray, check_positive_vector


class Encoder:
    """Incremental encoder with resolution ``Δ`` per joint and a zero offset within one count.

    ``q_meas = Δ · round((q − o) / Δ) + o`` with ``o`` the offset of the count grid relative to
    the joint zero; the error ``q_meas − q`` lies in ``[−Δ/2, Δ/2]``.

    Parameters
    ----------
    resolution : (n,) array_like — count size ``Δ`` [rad], > 0
    offset : (n,) array_like — grid offset ``o`` [rad], each in ``[−Δ/2, Δ/2)``
    """

    def __init__(self, resolution: FloatArray, offset: FloatArray) -> None:
        self.resolution = check_positive_vector("resolution", resolution, len(resolution))
        off = np.asarray(offset, dtype=float)
        if off.shape != self.resolution.shape:
            raise ValueError(f"offset must have shape {self.resolution.shape}, got {off.shape}")
        half = 0.5 * self.resolution
        if np.any(~np.isfinite(off)) or np.any(off < -half) or np.any(off >= half):
            raise ValueError(
                f"offset must lie in [-Δ/2, Δ/2) = ±{half.tolist()} rad, got {off.tolist()}"
            )
        self.offset = off

    @classmethod
    def with_random_offset(cls, resolution: FloatArray, rng: np.random.Generator) -> Encoder:
        """Encoder whose grid offset is drawn uniformly within one count."""
        res = np.asarray(resolution, dtype=float)
        return cls(res, rng.uniform(-0.5, 0.5, size=res.shape) * res)

    def measure(self, q: FloatArray) -> FloatArray:
        """Quantized reading ``(n,)`` [rad] of the true position ``q`` ``(n,)`` [rad]."""
        res = self.resolution
        return res * np.round((q - self.offset) / res) + self.offset


class DifferentiatedVelocity:
    """Backward difference ``(q_k − q_{k−1}) / T_s`` and, optionally, the same signal through a
    first-order low-pass :class:`~sensorless.core.filters.LowPass` of time constant ``τ_f``.

    ``update`` returns the raw difference and stores the filtered one in :attr:`filtered`, so
    each consumer can take the signal it was designed for.

    Parameters
    ----------
    period : float — sample period ``T_s`` [s], > 0
    tau_filter : float — filter time constant ``τ_f`` [s], >= 0 (0: filtered = raw)
    """

    def __init__(self, period: float, tau_filter: float = 0.0) -> None:
        self._lowpass = LowPass(period, tau_filter)
        self.period = self._lowpass.period
        self._q_prev: FloatArray | None = None
        self.filtered: FloatArray | None = None

    def reset(self, q: FloatArray, qd: FloatArray) -> None:
        """Start from reading ``q`` (n,) [rad] with velocity estimate ``qd`` (n,) [rad/s]."""
        self._q_prev = np.array(q, dtype=float)
        self._lowpass.reset(qd)
        self.filtered = self._lowpass.y

    def update(self, q: FloatArray) -> FloatArray:
        """Raw differenced velocity ``(n,)`` [rad/s] from the new reading ``q`` ``(n,)`` [rad]."""
        if self._q_prev is None:
            raise RuntimeError("DifferentiatedVelocity.update called before reset(q, qd)")
        raw = (q - self._q_prev) / self.period
        self._q_prev = np.array(q, dtype=float)
        self.filtered = self._lowpass.update(raw)
        return raw
