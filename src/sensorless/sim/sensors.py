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

    def filtered_now(self) -> FloatArray:
        """The filtered velocity of the last reading ``(n,)`` [rad/s]."""
        if self.filtered is None:
            raise RuntimeError("DifferentiatedVelocity read before reset(q, qd)")
        return self.filtered

    def update(self, q: FloatArray) -> FloatArray:
        """Raw differenced velocity ``(n,)`` [rad/s] from the new reading ``q`` ``(n,)`` [rad]."""
        if self._q_prev is None:
            raise RuntimeError("DifferentiatedVelocity.update called before reset(q, qd)")
        raw = (q - self._q_prev) / self.period
        self._q_prev = np.array(q, dtype=float)
        self.filtered = self._lowpass.update(raw)
        return raw


class JointSensors:
    """What the controller reads each sample: encoder positions (``encoder`` None: exact)
    and the velocity, differentiated through :class:`DifferentiatedVelocity` or exact.

    The first :meth:`read` starts the differentiator at rest (no earlier reading exists).
    """

    def __init__(self, encoder: Encoder | None, velocity: DifferentiatedVelocity | None) -> None:
        self.encoder = encoder
        self.velocity = velocity
        self._started = False

    def read(self, q: FloatArray, qd: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Measured ``(q, q̇)`` (n,) [rad, rad/s] from the true state ``q``, ``qd`` (n,)."""
        q_m = self.encoder.measure(q) if self.encoder is not None else q
        if self.velocity is None:
            self._started = True
            return q_m, qd
        if not self._started:
            self._started = True
            self.velocity.reset(q_m, np.zeros_like(q_m))
            return q_m, np.zeros_like(q_m)
        self.velocity.update(q_m)
        return q_m, self.velocity.filtered_now()
