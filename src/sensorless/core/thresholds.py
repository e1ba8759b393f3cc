"""State-dependent, two-level collision thresholds for real arms.

Why not a constant: in free motion the residual's model error grows with speed and
acceleration, and at rest a joint holds a torque anywhere within about its Coulomb
friction, depending on how it came to rest (stiction), so a robot at rest shows offsets of
several N·m that are not contacts. The threshold of joint ``i`` is therefore::

    θ_i = m · (a_i + b_i H‖q̇‖ + c_i H‖q̈‖) + β F_c,i H(w_i),   w_i = exp(−(q̇_i / v_band)²)

``H`` is a peak hold over the last ``hold_samples`` samples (the residual lags the state by
about ``1/K``), ``w_i`` is 1 at rest and at velocity reversals and 0 in steady motion, ``F_c``
the model's Coulomb friction, ``β`` its weight (1: the stiction band equals the Coulomb
level), ``m`` the margin. ``a, b, c`` come from contact-free logs (:func:`fit_envelope`).

Two levels, as industrial arms use: ``|r_i| > θ_i`` flags *contact* (cleared when the
residual falls back), ``|r_i| > collision_factor · θ_i`` flags *collision* (latched until
:meth:`~sensorless.core.monitor.CollisionMonitor.recover`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sensorless.core.faults import SensorFault, sample_fault
from sensorless.core.filters import SlidingMax
from sensorless.core.model import FloatArray, as_shaped

MAX_HOLD = 1_000_000  # samples: a peak hold longer than 1e6 samples holds no physics


@dataclass(frozen=True)
class StateThresholds:
    """Coefficients of the threshold model (module docstring), each ``(n,)``.

    Attributes
    ----------
    a : [N·m];  b : [N·m·s/rad];  c : [N·m·s²/rad];  coulomb : ``F_c`` [N·m]
    beta : weight of the stiction band [-];  v_band : its velocity width [rad/s]
    hold_samples : peak-hold length [samples];  margin : ``m`` [-]
    collision_factor : upper level / lower level [-], > 1
    """

    a: tuple[float, ...]
    b: tuple[float, ...]
    c: tuple[float, ...]
    coulomb: tuple[float, ...]
    beta: float = 1.0
    v_band: float = 0.05
    hold_samples: int = 30
    margin: float = 1.5
    collision_factor: float = 2.0

    def __post_init__(self) -> None:
        n = len(self.a)
        if n < 1:
            raise ValueError("StateThresholds.a must have one entry per joint, got none")
        for name in ("b", "c", "coulomb"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"StateThresholds.{name} must have {n} entries like a")
        for name in ("a", "b", "c", "coulomb"):
            if any(not (v >= 0 and math.isfinite(v)) for v in getattr(self, name)):
                raise ValueError(f"StateThresholds.{name} must be finite and >= 0")
        for name in ("beta", "v_band", "margin", "collision_factor"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"StateThresholds.{name} must be > 0, got {v!r}")
        if self.collision_factor <= 1:
            raise ValueError("StateThresholds.collision_factor must be > 1")
        if isinstance(self.hold_samples, bool) or not isinstance(self.hold_samples, int):
            raise ValueError(
                f"StateThresholds.hold_samples must be an integer, got {self.hold_samples!r}"
            )
        if not 1 <= self.hold_samples <= MAX_HOLD:
            raise ValueError(
                f"StateThresholds.hold_samples must be in 1..{MAX_HOLD}, got {self.hold_samples}"
            )
        with np.errstate(over="ignore"):
            coefficients = np.concatenate(self.coefficients())
        if not np.all(np.isfinite(coefficients)):
            raise ValueError(
                "StateThresholds: margin × (a, b, c) and beta × coulomb must be finite (they"
                " overflow; a level of inf × 0 at rest would read nan: no contact)"
            )

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.a)

    def features(self, qd: FloatArray, qdd: FloatArray) -> FloatArray:
        """Raw (unheld) features ``(…, n, 3)``: ``‖q̇‖``, ``‖q̈‖`` (all joints: the model
        error on one joint comes from the motion of all of them) and ``w_i``."""
        shape = qd.shape
        v = np.broadcast_to(np.linalg.norm(qd, axis=-1, keepdims=True), shape)
        acc = np.broadcast_to(np.linalg.norm(qdd, axis=-1, keepdims=True), shape)
        return np.stack([v, acc, np.exp(-((qd / self.v_band) ** 2))], axis=-1)

    def coefficients(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """``(m a, m b, m c, β F_c)``, each ``(n,)``: the level is
        ``m a + m b H‖q̇‖ + m c H‖q̈‖ + β F_c H(w)``, evaluated in this order by both the
        batch and the per-sample code, so that they agree bit for bit."""
        m = self.margin
        return (
            m * np.asarray(self.a, dtype=float),
            m * np.asarray(self.b, dtype=float),
            m * np.asarray(self.c, dtype=float),
            self.beta * np.asarray(self.coulomb, dtype=float),
        )

    def from_held(self, held: FloatArray) -> FloatArray:
        """Lower level ``(…, n)`` [N·m] from held features ``(…, n, 3)``."""
        ma, mb, mc, band = self.coefficients()
        return ma + mb * held[..., 0] + mc * held[..., 1] + band * held[..., 2]

    def levels(self, qd: FloatArray, qdd: FloatArray) -> FloatArray:
        """Lower (contact) level ``(N, n)`` [N·m] over a log: ``qd`` [rad/s], ``qdd``
        [rad/s²] ``(N, n)``; the upper level is ``collision_factor`` times it."""
        return self.from_held(running_max(self.features(qd, qdd), self.hold_samples))


def running_max(x: FloatArray, window: int) -> FloatArray:
    """Max over the last ``window`` samples (current one included) along axis 0."""
    out = np.array(x, dtype=float)
    span = 1
    while span < window:  # doubling: after each pass out[k] = max(x[k−2·span+1 … k])
        step = min(span, window - span)
        out[step:] = np.maximum(out[step:], out[:-step])
        span += step
    return out


def fit_envelope(
    r: FloatArray, feats: FloatArray, coulomb: FloatArray, beta: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The tightest envelope ``a + b H‖q̇‖ + c H‖q̈‖ + β F_c H(w) ≥ |r|`` on contact-free data.

    ``r`` (N, n) [N·m] residuals of contact-free logs, ``feats`` (N, n, 3) their *held*
    features. Per joint the linear program "minimize the mean threshold over the samples,
    subject to no sample above it, ``a, b, c ≥ 0``": for given ``b, c`` the best ``a`` is
    ``max_k (y_k − b x1_k − c x2_k)`` with ``y = |r| − β F_c H(w)``, so the program is the
    convex function ``f(b, c) = max_k(…) + b mean(x1) + c mean(x2)`` minimized over
    ``b, c ≥ 0`` (nested golden-section search; exact to the search tolerance).
    """
    n = r.shape[1]
    a, b, c = np.zeros(n), np.zeros(n), np.zeros(n)
    for i in range(n):
        y = np.abs(r[:, i]) - beta * coulomb[i] * feats[:, i, 2]
        x1, x2 = feats[:, i, 0], feats[:, i, 1]
        cost = functools.partial(_envelope_cost, y, x1, x2, float(x1.mean()), float(x2.mean()))
        top = float(np.max(y))  # slopes beyond top / mean(feature) cannot pay off
        b_max = top / float(x1.mean()) if x1.mean() > 0 else 0.0
        c_max = top / float(x2.mean()) if x2.mean() > 0 else 0.0

        def best_c(bi: float, cost: Callable[..., float] = cost, c_max: float = c_max) -> float:
            return _golden(lambda ci: cost(bi, ci), 0.0, max(c_max, 0.0))

        def cost_b(
            bi: float, cost: Callable[..., float] = cost, best_c: Callable[[float], float] = best_c
        ) -> float:
            return cost(bi, best_c(bi))

        b[i] = _golden(cost_b, 0.0, max(b_max, 0.0))
        c[i] = best_c(b[i])
        a[i] = max(0.0, float(np.max(y - b[i] * x1 - c[i] * x2)))
    return a, b, c


def _envelope_cost(
    y: FloatArray, x1: FloatArray, x2: FloatArray, m1: float, m2: float, bi: float, ci: float
) -> float:
    """Mean threshold of the tightest envelope with slopes ``bi``, ``ci`` (see fit_envelope)."""
    return max(0.0, float(np.max(y - bi * x1 - ci * x2))) + bi * m1 + ci * m2


def _golden(f: Callable[[float], float], lo: float, hi: float, iters: int = 40) -> float:
    """Minimizer of a convex ``f`` on ``[lo, hi]`` (golden-section search)."""
    if hi <= lo:
        return lo
    g = (math.sqrt(5.0) - 1.0) / 2.0
    x1, x2 = hi - g * (hi - lo), lo + g * (hi - lo)
    f1, f2 = f(x1), f(x2)
    for _ in range(iters):
        if f1 <= f2:
            hi, x2, f2 = x2, x1, f1
            x1 = hi - g * (hi - lo)
            f1 = f(x1)
        else:
            lo, x1, f1 = x1, x2, f2
            x2 = lo + g * (hi - lo)
            f2 = f(x2)
    x = 0.5 * (lo + hi)
    return min((lo, x, hi), key=f) if f(lo) < f(x) else x


class TwoLevelDetector:
    """The state-dependent thresholds one sample at a time, for a live robot.

    ``level(t, qd)`` takes the time [s] and measured velocity ``qd`` (n,) [rad/s]; ``q̈`` is
    the backward difference of ``q̇`` over the actual step (0 at the first sample), as
    :func:`sensorless.offline.analysis.signals` has it over a log, and the peak hold ``H`` is
    a :class:`~sensorless.core.filters.SlidingMax` of ``hold_samples`` (constant work per
    sample). The upper (collision) level is ``collision_factor`` times the returned one;
    :class:`~sensorless.core.monitor.CollisionMonitor` compares, latches and isolates.
    """

    def __init__(self, thresholds: StateThresholds) -> None:
        self.thresholds = thresholds
        th = thresholds
        self._ma, self._mb, self._mc, self._band = th.coefficients()
        self._hold = SlidingMax(th.hold_samples, (th.n + 2,))
        self._features = np.empty(th.n + 2)
        self._prev: tuple[float, FloatArray] | None = None
        self._zero = np.zeros(th.n)

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.thresholds.n

    @property
    def collision_factor(self) -> float:
        """Upper level / lower level."""
        return self.thresholds.collision_factor

    def reset(self) -> None:
        """Forget the peak-hold history and the previous sample."""
        self._hold.reset()
        self._prev = None

    def level(self, t: float, qd: FloatArray) -> FloatArray:
        """Lower (contact) level ``(n,)`` [N·m] (module docstring). A time stamp that is not
        finite or does not increase, or a non-finite velocity, raises
        :class:`~sensorless.core.faults.SensorFault` and leaves the detector as it was (a
        nan in the peak hold would blind it for ``hold_samples``); wrong shapes raise
        ``ValueError``."""
        th = self.thresholds
        qd = as_shaped("qd", qd, th.n)
        fault = sample_fault(
            t, self._prev[0] if self._prev else None, self._zero, qd, self._zero, None
        )
        if fault is not None:
            raise SensorFault(fault)
        return self.step(t, qd)

    def step(self, t: float, qd: FloatArray) -> FloatArray:
        """:meth:`level` for a sample the caller has checked (float64 ``(n,)``, no fault)."""
        th = self.thresholds
        f = self._features
        f[0] = math.sqrt(qd.dot(qd))  # ‖q̇‖, as np.linalg.norm computes it for a vector
        if self._prev is None:
            f[1] = 0.0
        else:
            t_prev, qd_prev = self._prev
            qdd = (qd - qd_prev) / (t - t_prev)
            f[1] = math.sqrt(qdd.dot(qdd))
        w = f[2:]
        np.divide(qd, th.v_band, out=w)
        np.square(w, out=w)
        np.negative(w, out=w)
        np.exp(w, out=w)
        self._prev = (t, qd.copy())
        held = self._hold.update(f)
        level = self._ma + self._mb * held[0]  # the order of StateThresholds.from_held
        level += self._mc * held[1]
        level += self._band * held[2:]
        return level
