"""Generalized-momentum residual (eq. 5) in discrete time.

Continuous time (eqs. 3, 5, 6)::

    ṗ = τ + τ_c − α(q, q̇),   r = K [p − p(0) − ∫(τ − α + r) dt],   ṙ = K (τ_c − r)

Discretization
--------------
Over one sample ``[t_{k−1}, t_k]`` of length ``Δt_k`` the momentum balance gives the mean
contact torque without acceleration or ``M⁻¹``::

    τ̄_c,k = (p_k − p_{k−1}) / Δt_k − τ_{k−1} + (α_{k−1} + α_k) / 2

* ``τ_{k−1}`` is the torque *applied* over the interval (zero-order hold), so its integral is
  exact; ``α`` is integrated by the trapezoidal rule (error ``O(Δt³ α̈)`` per step).
* The residual filter ``ṙ = K(τ_c − r)`` is then integrated **exactly** for a contact torque
  constant over the sample (ZOH-equivalent of eq. 7)::

      r_k = Φ_k r_{k−1} + (I − Φ_k) τ̄_c,k,   Φ_k = exp(−K Δt_k)

Why: (i) the step response is exactly ``1 − exp(−K t_k)`` at the samples, with unit DC gain,
for any ``K Δt`` (forward Euler of eq. 5 is unstable for ``K Δt > 2``); (ii) ``Δt_k`` may vary
from sample to sample, as in real logs; (iii) it is algebraically the integral form of eq. (5)
with a quadrature for the ``∫r`` term, so the residual does not drift: errors in ``p`` are
forgotten with time constant ``1/K``.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from sensorless.core import native
from sensorless.core.model import (
    FloatArray,
    RobotModel,
    as_vector,
    check_positive_vector,
    check_time,
    check_vector,
)

MAX_K_STEP = 2.0
"""The largest observer gain times the sample period, ``K T_s``, a log or a scenario may use:
beyond it the residual's time constant ``1/K`` is shorter than half a sample period, and the
residual follows the noise of each sample rather than the contact."""


class ObserverState(NamedTuple):
    """State carried between samples.

    Attributes
    ----------
    t : float — time of the last sample [s]
    p : (n,) ndarray — generalized momentum at the last sample [N·m·s]
    alpha : (n,) ndarray — ``α`` at the last sample [N·m]
    r : (n,) ndarray — residual at the last sample [N·m]
    """

    t: float
    p: FloatArray
    alpha: FloatArray
    r: FloatArray


def observer_init(model: RobotModel, t: float, q: FloatArray, qd: FloatArray) -> ObserverState:
    """Initial state at time ``t`` [s] from ``q`` (n,) [rad], ``qd`` (n,) [rad/s]; ``r(0) = 0``."""
    p = model.momentum(q, qd)
    return ObserverState(t=float(t), p=p, alpha=model.alpha(q, qd), r=np.zeros(model.n))


def observer_step(
    model: RobotModel,
    K: FloatArray,
    state: ObserverState,
    t: float,
    q: FloatArray,
    qd: FloatArray,
    tau_prev: FloatArray,
    phi: FloatArray | None = None,
) -> ObserverState:
    """One sample of the discrete residual (see module docstring). Pure function.

    Parameters
    ----------
    K : (n,) ndarray — diagonal observer gains [1/s]
    state : state at the previous sample
    t : float — time of this sample [s], ``> state.t``
    q, qd : (n,) ndarray — measured joint position [rad] and velocity [rad/s] at ``t``
    tau_prev : (n,) ndarray — torque applied over ``[state.t, t]`` [N·m]
    phi : (n,) ndarray, optional — ``exp(−K Δt)`` if the caller has it (fixed-rate loops)
    """
    dt = t - state.t
    if not dt > 0.0:
        raise ValueError(f"sample time must increase: t={t!r} after t={state.t!r}")
    p = model.momentum(q, qd)
    alpha = model.alpha(q, qd)
    tau_c_mean = (p - state.p) / dt - tau_prev + 0.5 * (state.alpha + alpha)
    if phi is None:
        phi = np.exp(-K * dt)
    r = phi * state.r + (1.0 - phi) * tau_c_mean
    return ObserverState(t=float(t), p=p, alpha=alpha, r=r)


def native_dynamics(model: RobotModel) -> Any | None:
    """The native core's dynamics of ``model`` (its ``native()``), or ``None`` when the model
    has none or the native core is not available (:mod:`sensorless.core.native`)."""
    get = getattr(model, "native", None)
    return get() if callable(get) else None


class MomentumObserver:
    """Per-sample momentum observer (eq. 5): ``reset(t, q, qd)``, then ``update(...) -> r``.

    Parameters
    ----------
    model : RobotModel — supplies ``M(q)`` and ``α(q, q̇)``
    K : float or (n,) array_like — diagonal gains ``K_i > 0`` [1/s]; eq. (7) bandwidths

    With the native core built and a model it covers (:meth:`PinocchioModel.native`,
    :meth:`Planar2R.native`), each sample runs in C++ with this arithmetic (the functions
    above stay the reference). A model never changes (a payload is a new model, with its own
    observer), so the engine chosen at :meth:`reset` stays. A copy or pickle of an observer
    goes on, from the same state, on the Python path until its next :meth:`reset`.
    """

    def __init__(self, model: RobotModel, K: float | FloatArray) -> None:
        self.model = model
        self.K = check_positive_vector("K", K, model.n).copy()
        self.K.flags.writeable = False  # exp(−K Δt) is cached: K must not change under it
        self._state: ObserverState | None = None
        self._phi_dt = math.nan
        self._phi = np.ones(model.n)
        self._native: Any = None  # sensorless._native.MomentumObserver once reset
        self._native_dyn: Any = None  # the native dynamics it runs on

    @property
    def state(self) -> ObserverState | None:
        """The state at the last sample (``None`` before :meth:`reset`); setting it continues
        from that state (on the Python path until the next :meth:`reset`)."""
        nat = self._native
        if nat is not None:
            return ObserverState(t=nat.t, p=nat.p, alpha=nat.alpha, r=nat.r)
        return self._state

    @state.setter
    def state(self, state: ObserverState | None) -> None:
        self._native = self._native_dyn = None
        self._state = state
        self._phi_dt = math.nan

    def __getstate__(self) -> dict[str, Any]:
        """Pickle and copy without the native objects: the copy holds the state itself."""
        state = self.__dict__.copy()
        state["_state"] = self.state
        state["_native"] = state["_native_dyn"] = None
        state["_phi_dt"] = math.nan
        return state

    def reset(self, t: float, q: FloatArray, qd: FloatArray) -> None:
        """Start at time ``t`` [s] with ``r = 0``; ``q`` (n,) [rad], ``qd`` (n,) [rad/s]."""
        n = self.model.n
        t, q, qd = check_time(t), check_vector("q", q, n), check_vector("qd", qd, n)
        dyn = native_dynamics(self.model)
        if dyn is not None:
            nat = self._native
            if nat is None or self._native_dyn is not dyn:
                ext = native.module()
                assert ext is not None  # a native dynamics object implies the extension
                nat = ext.MomentumObserver(dyn, np.ascontiguousarray(self.K))
            nat.reset(t, q, qd)
            self._native, self._native_dyn, self._state = nat, dyn, None
            return
        self._native = self._native_dyn = None
        self._state = observer_init(self.model, t, q, qd)

    def update(self, t: float, q: FloatArray, qd: FloatArray, tau_prev: FloatArray) -> FloatArray:
        """Residual ``r`` (n,) [N·m] at time ``t`` [s].

        ``tau_prev`` (n,) [N·m] is the torque applied since the previous sample.
        """
        nat = self._native
        if nat is not None:
            try:  # float64 arrays of the right shape, finite, t increasing: straight through
                return nat.update(t, q, qd, tau_prev)
            except (TypeError, ValueError):
                pass  # the checks below convert the input or name what is wrong
        n = self.model.n
        state = self.state
        if state is not None and not check_time(t) > state.t:
            raise ValueError(f"sample time must increase: t={t!r} after t={state.t!r}")
        r = self.step(
            t, as_vector("q", q, n), as_vector("qd", qd, n), as_vector("tau_prev", tau_prev, n)
        )
        return r.copy()  # the state's own array stays the observer's

    def step(self, t: float, q: FloatArray, qd: FloatArray, tau_prev: FloatArray) -> FloatArray:
        """:meth:`update` for inputs the caller has validated (each a finite float64 array of
        shape ``(n,)``), as :class:`~sensorless.core.monitor.CollisionMonitor` does once.
        Returns the state's residual array itself: the caller must not modify it."""
        nat = self._native
        if nat is not None:
            try:
                return nat.update(t, q, qd, tau_prev)
            except TypeError:  # a view that is not contiguous float64: one copy each
                c = np.ascontiguousarray
                return nat.update(t, c(q, float), c(qd, float), c(tau_prev, float))
        if self._state is None:
            raise RuntimeError("MomentumObserver.update called before reset(t, q, qd)")
        dt = t - self._state.t
        if dt != self._phi_dt:  # exp(−K Δt) is recomputed only when the sample time changes
            self._phi_dt, self._phi = dt, np.exp(-self.K * dt)
        self._state = observer_step(self.model, self.K, self._state, t, q, qd, tau_prev, self._phi)
        return self._state.r


def check_log(
    model: RobotModel,
    K: float | FloatArray,
    t: FloatArray,
    q: FloatArray,
    qd: FloatArray,
    tau: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Validate a recorded log for the residual: gains ``K`` (n,) > 0, ``t`` (N,) strictly
    increasing, ``q``, ``qd``, ``tau`` (N, n) finite; errors name the array, row and column.
    Returns them as float arrays."""
    n = model.n
    Kv = check_positive_vector("K", K, n)
    t = np.asarray(t, dtype=float)
    arrays = {"q": np.asarray(q, float), "qd": np.asarray(qd, float), "tau": np.asarray(tau, float)}
    if t.ndim != 1 or t.size < 1:
        raise ValueError(f"t must have shape (N,) with N >= 1, got {t.shape}")
    for name, arr in arrays.items():
        if arr.shape != (t.size, n):
            raise ValueError(f"{name} must have shape ({t.size}, {n}), got {arr.shape}")
        bad = np.argwhere(~np.isfinite(arr))
        if bad.size:
            raise ValueError(f"{name} is not finite at row {bad[0][0]}, column {bad[0][1]}")
    steps = np.diff(t)
    if np.any(~(steps > 0)):
        k = int(np.argmax(~(steps > 0))) + 1
        raise ValueError(
            f"t must be strictly increasing: t[{k}] = {float(t[k])!r} s after {float(t[k - 1])!r} s"
        )
    q, qd, tau = arrays["q"], arrays["qd"], arrays["tau"]
    return Kv, t, q, qd, tau


def run_observer(
    model: RobotModel,
    K: float | FloatArray,
    t: FloatArray,
    q: FloatArray,
    qd: FloatArray,
    tau: FloatArray,
) -> FloatArray:
    """Residual over a recorded log, with the same arithmetic as :class:`MomentumObserver`
    (native when it is: equal to its ``update`` bit for bit, either way).

    Parameters
    ----------
    t : (N,) ndarray — strictly increasing sample times [s]
    q, qd : (N, n) ndarray — measured joint positions [rad] and velocities [rad/s]
    tau : (N, n) ndarray — torque applied from sample ``k`` to ``k+1`` [N·m]
        (the last row is unused)

    Returns
    -------
    r : (N, n) ndarray — residual [N·m], ``r[0] = 0``
    """
    Kv, t, q, qd, tau = check_log(model, K, t, q, qd, tau)
    dyn = native_dynamics(model)
    if dyn is not None:  # the native observer, sample by sample: equal to update() bit for bit
        c = np.ascontiguousarray
        return dyn.residual_batch(c(Kv), c(t), c(q), c(qd), c(tau))
    n = model.n
    r = np.zeros((t.size, n))
    state = observer_init(model, t[0], q[0], qd[0])
    for k in range(1, t.size):
        state = observer_step(model, Kv, state, t[k], q[k], qd[k], tau[k - 1])
        r[k] = state.r
    return r
