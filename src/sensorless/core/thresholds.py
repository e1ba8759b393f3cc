"""State-dependent, two-level collision thresholds for real arms.

Why not a constant: in free motion the residual's model error grows with speed and
acceleration, and at rest a joint holds a torque anywhere within about its Coulomb
friction, depending on how it came to rest (stiction), so a robot at rest shows offsets of
several N·m that are not contacts. The threshold of joint ``i`` is therefore::

    θ_i = m · (a_i + b_i H‖q̇‖ + c_i H‖q̈‖ + d_i H|g_i(q)| + e_i H|q̇_i|) + β F_c,i H(w_i),
    w_i = exp(−(q̇_i / v_band)²)

``H`` is a peak hold over the last ``hold_samples`` samples (the residual lags the state by
about ``1/K``), ``w_i`` is 1 at rest and at velocity reversals and 0 in steady motion, ``F_c``
the model's Coulomb friction, ``β`` its weight (1: the stiction band equals the Coulomb
level), ``m`` the margin. ``a, b, c, d`` come from contact-free logs (:func:`fit_envelope`).

The load term ``d_i H|g_i(q)|``: a gear's friction, and the error of a friction model fitted
at other loads, grow with the torque the joint transmits — a joint leaving a reversal under
143 N·m of gravity load holds several N·m more than the same joint unloaded, whatever its
speed. ``|g_i(q)|`` is that load as far as it is known without acceleration and without the
contact itself (the measured torque would raise the level with the contact it must see).
``d`` empty means zero (no load term).

The own-speed term ``e_i H|q̇_i|``: a joint's friction error grows with its own speed, which
the norm ``‖q̇‖`` of all joints hides when one joint moves alone (a single-joint sweep reads
``‖q̇‖ = |q̇_i|``, far below any all-joint motion of the same ``|q̇_i|``). ``e`` empty means
zero.

Two levels, as industrial arms use: ``|r_i| > θ_i`` flags *contact* (cleared when the
residual falls back), ``|r_i| > collision_factor · θ_i`` flags *collision* (latched until
:meth:`~sensorless.core.monitor.CollisionMonitor.recover`).
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from sensorless.core import native
from sensorless.core.faults import SensorFault, sample_fault
from sensorless.core.filters import SlidingMax
from sensorless.core.model import FloatArray, RobotModel, as_shaped
from sensorless.core.observer import native_dynamics

MODELS = ("state", "state_no_load", "constant")  # a joint's threshold model (StateThresholds)
MAX_HOLD = 1_000_000  # samples: a peak hold longer than 1e6 samples holds no physics


@dataclass(frozen=True)
class StateThresholds:
    """Coefficients of the threshold model (module docstring), each ``(n,)``.

    Attributes
    ----------
    a : [N·m];  b : [N·m·s/rad];  c : [N·m·s²/rad];  coulomb : ``F_c`` [N·m]
    d : load term [-] per N·m of ``|g_i(q)|`` (empty: none)
    e : own-speed term [N·m·s/rad] per rad/s of ``|q̇_i|`` (empty: none)
    beta : weight of the stiction band [-];  v_band : its velocity width [rad/s]
    hold_samples : peak-hold length [samples];  margin : ``m`` [-]
    collision_factor : upper level / lower level [-], > 1
    models : per joint, which threshold model it got (empty: all ``"state"``) — ``"state"``
        (the level above), ``"state_no_load"`` (``d_i = 0``) or ``"constant"`` (``θ_i = m_i
        a_i``: ``b_i = c_i = d_i = 0`` and no stiction band); calibration picks it by
        held-out error (:mod:`sensorless.offline.validation`)
    margins : per joint margin ``m_i`` [-] (empty: ``margin`` on every joint)
    """

    a: tuple[float, ...]
    b: tuple[float, ...]
    c: tuple[float, ...]
    coulomb: tuple[float, ...]
    d: tuple[float, ...] = ()
    beta: float = 1.0
    v_band: float = 0.05
    hold_samples: int = 30
    margin: float = 1.5
    collision_factor: float = 2.0
    models: tuple[str, ...] = ()
    margins: tuple[float, ...] = ()
    e: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        n = len(self.a)
        if n < 1:
            raise ValueError("StateThresholds.a must have one entry per joint, got none")
        for name in ("b", "c", "coulomb", *(k for k in ("d", "e") if getattr(self, k))):
            if len(getattr(self, name)) != n:
                raise ValueError(f"StateThresholds.{name} must have {n} entries like a")
        self._check_joint_models(n)
        for name in ("a", "b", "c", "coulomb", "d", "e"):
            if any(not (v >= 0 and math.isfinite(v)) for v in getattr(self, name)):
                raise ValueError(f"StateThresholds.{name} must be finite and >= 0")
        for name in ("beta", "v_band", "margin", "collision_factor"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"StateThresholds.{name} must be > 0, got {v!r}")
        if self.collision_factor <= 1:
            raise ValueError("StateThresholds.collision_factor must be > 1")
        for name, top in (("collision_factor", 100.0), ("beta", 100.0), ("margin", 1e3)):
            if getattr(self, name) > top:
                raise ValueError(
                    f"StateThresholds.{name} must be <= {top:g}, got {getattr(self, name)!r}:"
                    " a level that far above the model error detects nothing"
                )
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

    def _check_joint_models(self, n: int) -> None:
        for name in ("models", "margins"):
            values = getattr(self, name)
            if values and len(values) != n:
                raise ValueError(
                    f"StateThresholds.{name} has {len(values)} entries and a {n}: one per joint"
                )
        for i, kind in enumerate(self.models):
            if kind not in MODELS:
                raise ValueError(
                    f"StateThresholds.models[{i}] = {kind!r}: expected one of {list(MODELS)}"
                )
            terms = {"b": self.b[i], "c": self.c[i]} if kind == "constant" else {}
            if kind == "constant" and self.e:
                terms["e"] = self.e[i]
            if kind != "state" and self.d:
                terms["d"] = self.d[i]
            nonzero = [k for k, v in terms.items() if v != 0]
            if nonzero:
                raise ValueError(
                    f"StateThresholds.{nonzero[0]}[{i}] = {terms[nonzero[0]]!r}: joint {i + 1}'s"
                    f" model is {kind!r}, which has no such term (must be 0)"
                )
        for i, m in enumerate(self.margins):
            if not (math.isfinite(m) and 0 < m <= 1e3):
                raise ValueError(f"StateThresholds.margins[{i}] must be in (0, 1000], got {m!r}")

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.a)

    def with_margin(self, margin: float) -> StateThresholds:
        """The same levels at one ``margin`` on every joint (per-joint margins dropped)."""
        return replace(self, margin=float(margin), margins=())

    def joint_margins(self) -> FloatArray:
        """``m_i`` per joint ``(n,)`` [-]."""
        if self.margins:
            return np.asarray(self.margins, dtype=float)
        return np.full(self.n, self.margin)

    @property
    def load_term(self) -> bool:
        """Whether the level has a load term (then it needs ``|g(q)|``)."""
        return any(v > 0 for v in self.d)

    @property
    def own_speed(self) -> bool:
        """Whether the level has the own-speed term ``e_i H|q̇_i|``."""
        return any(v > 0 for v in self.e)

    def features(
        self, qd: FloatArray, qdd: FloatArray, load: FloatArray | None = None
    ) -> FloatArray:
        """Raw (unheld) features ``(…, n, 5)``: ``‖q̇‖``, ``‖q̈‖`` (all joints: the model
        error on one joint comes from the motion of all of them), ``w_i``, the load
        ``|g_i(q)|`` (``load`` (…, n) [N·m]; zero if not given) and the joint's own
        ``|q̇_i|``."""
        shape = qd.shape
        v = np.broadcast_to(np.linalg.norm(qd, axis=-1, keepdims=True), shape)
        acc = np.broadcast_to(np.linalg.norm(qdd, axis=-1, keepdims=True), shape)
        g = np.zeros(shape) if load is None else np.abs(load)
        w = np.exp(-((qd / self.v_band) ** 2))
        return np.stack([v, acc, w, g, np.abs(qd)], axis=-1)

    def coefficients(
        self,
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """``(m a, m b, m c, β F_c, m d, m e)``, each ``(n,)``: the level is
        ``m a + m b H‖q̇‖ + m c H‖q̈‖ + β F_c H(w) + m d H|g| + m e H|q̇_i|``, evaluated in this
        order by both the batch and the per-sample code, so that they agree bit for bit."""
        m = self.joint_margins()
        n = len(self.a)
        band = self.beta * np.asarray(self.coulomb, dtype=float)
        if self.models:
            band = np.where(np.asarray(self.models) == "constant", 0.0, band)
        return (
            m * np.asarray(self.a, dtype=float),
            m * np.asarray(self.b, dtype=float),
            m * np.asarray(self.c, dtype=float),
            band,
            m * (np.asarray(self.d, dtype=float) if self.d else np.zeros(n)),
            m * (np.asarray(self.e, dtype=float) if self.e else np.zeros(n)),
        )

    def from_held(self, held: FloatArray) -> FloatArray:
        """Lower level ``(…, n)`` [N·m] from held features ``(…, n, 5)``."""
        ma, mb, mc, band, md, me = self.coefficients()
        level = ma + mb * held[..., 0] + mc * held[..., 1] + band * held[..., 2]
        if self.load_term:
            level = level + md * held[..., 3]
        if self.own_speed:
            level = level + me * held[..., 4]
        return level

    def levels(self, qd: FloatArray, qdd: FloatArray, load: FloatArray | None = None) -> FloatArray:
        """Lower (contact) level ``(N, n)`` [N·m] over a log: ``qd`` [rad/s], ``qdd``
        [rad/s²], ``load`` = ``g(q)`` [N·m] ``(N, n)`` (needed with a load term); the upper
        level is ``collision_factor`` times it."""
        if self.load_term and load is None:
            raise ValueError("thresholds with a load term need load = g(q) per sample")
        return self.from_held(running_max(self.features(qd, qdd, load), self.hold_samples))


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
    r: FloatArray,
    feats: FloatArray,
    coulomb: FloatArray,
    beta: float,
    load_term: bool = True,
    own_speed: bool = False,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """The tightest envelope ``a + b H‖q̇‖ + c H‖q̈‖ + d H|g| + e H|q̇_i| + β F_c H(w) ≥ |r|`` on
    contact-free data, per joint the linear program "minimize the mean threshold over the
    samples subject to no sample above it, ``a, b, c, d, e ≥ 0``" (HiGHS through
    ``scipy.optimize.linprog``; only the samples on the upper convex hull can bind, so each
    joint's program keeps the samples that are the largest ``y`` in their feature cell).

    ``r`` (N, n) [N·m] residuals of contact-free logs, ``feats`` (N, n, 5) their *held*
    features; ``load_term=False`` fixes ``d = 0``, ``own_speed=False`` ``e = 0``. Returns
    ``a, b, c, d, e``, each ``(n,)``."""
    from scipy.optimize import linprog

    n = r.shape[1]
    out = np.zeros((5, n))
    for i in range(n):
        y = np.abs(r[:, i]) - beta * coulomb[i] * feats[:, i, 2]
        X = np.column_stack([np.ones(len(y)), feats[:, i, 0], feats[:, i, 1], feats[:, i, 3],
                             feats[:, i, 4]])  # fmt: skip
        use = [0, 1, 2]
        if load_term and feats[:, i, 3].max() >= 1e-6:  # no load (or rounding): no d
            use.append(3)
        if own_speed:
            use.append(4)
        X = X[:, use]
        keep = _candidates(X[:, 1:], y)
        cost = X.mean(axis=0)
        res = linprog(
            cost,
            A_ub=-X[keep],
            b_ub=-y[keep],
            bounds=[(0, None)] * X.shape[1],
            method="highs",
        )
        if res.status != 0:  # pragma: no cover - bounded and feasible by construction
            raise RuntimeError(f"threshold envelope of joint {i + 1}: {res.message}")
        coef = np.maximum(res.x, 0.0)
        coef[0] = max(0.0, float(np.max(y - X[:, 1:] @ coef[1:])))  # no sample above, exactly
        out[use, i] = coef
    return out[0], out[1], out[2], out[3], out[4]


def _candidates(x: FloatArray, y: FloatArray, cells: int = 64) -> np.ndarray:
    """Indices of the samples that can bind the envelope: the largest ``y`` in each cell of
    a ``cells``-per-feature grid over ``x`` (N, k) [features >= 0], plus the largest ``y``
    overall. Every other sample lies under one of these in every feature and in ``y``... not
    exactly (a cell is not a point), so the envelope is re-checked against all samples by
    raising ``a`` (see :func:`fit_envelope`)."""
    span = x.max(axis=0)
    span[span <= 0] = 1.0
    idx = np.minimum((x / span * cells).astype(int), cells - 1)
    key = np.ravel_multi_index(idx.T, (cells,) * x.shape[1])
    order = np.lexsort((-y, key))
    first = np.ones(len(order), dtype=bool)
    first[1:] = key[order][1:] != key[order][:-1]
    return np.union1d(order[first], [int(np.argmax(y))])


class StateLevels:
    """The state-dependent thresholds one sample at a time, for a live robot.

    ``level(t, qd, q)`` takes the time [s], measured velocity ``qd`` (n,) [rad/s] and position
    ``q`` (n,) [rad] (used only by a load term, through ``model.g(q)``: then give ``model``);
    ``q̈`` is the backward difference of ``q̇`` over the actual step (0 at the first sample),
    as :func:`sensorless.offline.signals.signals` has it over a log, and the peak hold ``H``
    is a :class:`~sensorless.core.filters.SlidingMax` of ``hold_samples`` (constant work per
    sample). The upper (collision) level is ``collision_factor`` times the returned one;
    :class:`~sensorless.core.monitor.CollisionMonitor` compares, latches and isolates.
    """

    def __init__(self, thresholds: StateThresholds, model: RobotModel | None = None) -> None:
        self.thresholds = thresholds
        th = thresholds
        if th.load_term and model is None:
            raise ValueError("thresholds with a load term need the model (for g(q))")
        if model is not None and model.n != th.n:
            raise ValueError(f"model has {model.n} joints, the thresholds {th.n}")
        self.model = model if th.load_term else None
        self._ma, self._mb, self._mc, self._band, self._md, self._me = th.coefficients()
        self._own = 2 * th.n + 2 if self.model is not None else th.n + 2  # |q̇_i| start here
        width = self._own + th.n if th.own_speed else self._own
        self._hold = SlidingMax(th.hold_samples, (width,))
        self._features = np.empty(width)
        self._prev: tuple[float, FloatArray] | None = None
        self._zero = np.zeros(th.n)
        self._owner: weakref.ref[object] | None = None
        self._native = self._native_twin(self.model)

    def __getstate__(self) -> dict[str, Any]:
        """Pickle and copy without the native twin: a copy taken from the native path starts
        with an empty peak hold (as after :meth:`reset`); :meth:`reset` restores the twin."""
        state = self.__dict__.copy()
        if state["_native"] is not None:
            state["_hold"] = SlidingMax(self.thresholds.hold_samples, self._hold.shape)
            state["_prev"] = None
        state["_native"] = state["_dyn"] = None
        state["_owner"] = None
        return state

    def _native_twin(self, model: RobotModel | None) -> Any:
        """The native core's levels with these coefficients (``None`` without it, or when
        the load term's model has no native dynamics): same levels, to rounding."""
        ext = native.module()
        dyn = native_dynamics(model) if model is not None else None
        self._dyn = dyn
        if ext is None or (model is not None and dyn is None):
            return None
        th = self.thresholds
        c = np.ascontiguousarray
        return ext.StateLevels(
            c(self._ma), c(self._mb), c(self._mc), c(self._band), c(self._md), float(th.v_band),
            th.hold_samples, model is not None, float(th.collision_factor), dyn,
            list(self._me) if th.own_speed else [],
        )  # fmt: skip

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
        self._native = self._native_twin(self.model)

    def _t_prev(self) -> float | None:
        """Time of the previous sample [s] (``None`` before the first)."""
        if self._native is not None:
            t = self._native.t_prev
            return None if math.isnan(t) else float(t)
        return self._prev[0] if self._prev else None

    def claim(self, owner: object) -> None:
        """Bind to one monitor: a second one would reset and then share the peak hold (one
        arm's state feeding another's levels); ``ValueError`` if another owns it."""
        current = self._owner() if self._owner is not None else None
        if current is not None and current is not owner:
            raise ValueError(
                "this StateLevels serves another CollisionMonitor (its peak hold is that"
                " arm's state): give each monitor its own"
            )
        self._owner = weakref.ref(owner)

    def level(self, t: float, qd: FloatArray, q: FloatArray | None = None) -> FloatArray:
        """Lower (contact) level ``(n,)`` [N·m] (class docstring). A time stamp that is not
        finite or does not increase, or a non-finite velocity or position, raises
        :class:`~sensorless.core.faults.SensorFault` and leaves the levels as they were (a
        nan in the peak hold would blind it for ``hold_samples``); wrong shapes raise
        ``ValueError``."""
        th = self.thresholds
        qd = as_shaped("qd", qd, th.n)
        if self.model is not None:
            if q is None:
                raise ValueError("these levels have a load term: give q")
            q = as_shaped("q", q, th.n)
        fault = sample_fault(
            t, self._t_prev(), self._zero if q is None else q, qd, self._zero, None,
        )  # fmt: skip
        if fault is not None:
            raise SensorFault(fault)
        return self.step(t, qd, q)

    def step(self, t: float, qd: FloatArray, q: FloatArray | None = None) -> FloatArray:
        """:meth:`level` for a sample the caller has checked (float64 ``(n,)``, no fault)."""
        if self._native is not None:
            try:
                return self._native.level(t, qd, q)
            except TypeError:  # a view that is not contiguous float64: one copy
                c = np.ascontiguousarray
                return self._native.level(t, c(qd, float), None if q is None else c(q, float))
        th = self.thresholds
        n = th.n
        f = self._features
        f[0] = math.sqrt(qd.dot(qd))  # ‖q̇‖, as np.linalg.norm computes it for a vector
        if self._prev is None:
            f[1] = 0.0
        else:
            t_prev, qd_prev = self._prev
            qdd = (qd - qd_prev) / (t - t_prev)
            f[1] = math.sqrt(qdd.dot(qdd))
        w = f[2 : n + 2]
        np.divide(qd, th.v_band, out=w)
        np.square(w, out=w)
        np.negative(w, out=w)
        np.exp(w, out=w)
        if self.model is not None:
            if q is None:
                raise ValueError("these levels have a load term: give q")
            np.abs(self.model.g(q), out=f[n + 2 : 2 * n + 2])
        if th.own_speed:
            np.abs(qd, out=f[self._own :])
        self._prev = (t, qd.copy())
        held = self._hold.update(f)
        level = self._ma + self._mb * held[0]  # the order of StateThresholds.from_held
        level += self._mc * held[1]
        level += self._band * held[2 : n + 2]
        if self.model is not None:
            level = level + self._md * held[n + 2 : 2 * n + 2]
        if th.own_speed:
            level = level + self._me * held[self._own :]
        return level
