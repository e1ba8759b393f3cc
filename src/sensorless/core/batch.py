"""The momentum residual over a whole recorded log at once (offline analysis).

Same arithmetic as :func:`sensorless.core.observer.run_observer` (see that module for the
discretization), organized for speed: the model terms ``p_k = M(q_k) q̇_k`` and ``α_k`` are
computed in one tight pass (:func:`momentum_and_alpha`), the rest is array arithmetic. The
first-order recursion ``r_k = Φ_k r_{k−1} + (1 − Φ_k) τ̄_c,k`` with time-varying
``Φ_k = exp(−K Δt_k)`` (non-uniform sample times) is solved blockwise in closed form: within a
block, ``r_k = P_k (r_0 + Σ_{j≤k} u_j / P_j)`` with ``P_k = Π Φ`` and ``u = (1 − Φ) τ̄_c``;
blocks are short enough (``Σ K Δt ≤ 50``) that ``1 / P`` stays far from overflow.
"""

from __future__ import annotations

import numpy as np

from sensorless.core import native
from sensorless.core.model import FloatArray, RobotModel
from sensorless.core.observer import check_log, native_dynamics

_BLOCK_DECAY = 50.0  # max K·(block duration): exp(50) ≈ 5e21, well inside float64


def momentum_and_alpha(
    model: RobotModel, q: FloatArray, qd: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """``p = M(q) q̇`` [N·m·s] and ``α(q, q̇)`` [N·m], each ``(N, n)``, for ``q``, ``qd``
    ``(N, n)`` [rad], [rad/s]. Uses the model's own batch method when it has one."""
    batch = getattr(model, "momentum_and_alpha_batch", None)
    if batch is not None:
        return batch(q, qd)
    p = np.array([model.momentum(qk, vk) for qk, vk in zip(q, qd, strict=True)])
    a = np.array([model.alpha(qk, vk) for qk, vk in zip(q, qd, strict=True)])
    return p, a


def residual_from_terms(
    t: FloatArray, p: FloatArray, alpha: FloatArray, tau: FloatArray, K: FloatArray
) -> FloatArray:
    """Residual ``(N, n)`` [N·m] from sample times ``t`` (N,) [s] (strictly increasing),
    ``p``, ``alpha``, ``tau`` (N, n) (``tau[k]`` applied over ``[t_k, t_{k+1}]``) and gains
    ``K`` (n,) [1/s]; ``r[0] = 0``."""
    N, n = p.shape
    r = np.zeros((N, n))
    if N < 2:
        return r
    dt = np.diff(t)[:, None]
    tau_c = (p[1:] - p[:-1]) / dt - tau[:-1] + 0.5 * (alpha[:-1] + alpha[1:])
    r[1:] = first_order_recursion(-K[None, :] * dt, tau_c, np.zeros(n))
    return r


def first_order_recursion(log_phi: FloatArray, x: FloatArray, y0: FloatArray) -> FloatArray:
    """``y_k = Φ_k y_{k−1} + (1 − Φ_k) x_k`` for k = 1…M, ``Φ_k = exp(log_phi_k)``, all
    ``(M, n)``, from ``y0`` (n,): the exact ZOH response of ``ẏ = a (x − y)`` sample by
    sample (``log_phi = −a Δt``), solved blockwise in closed form (module docstring)."""
    M = len(x)
    y = np.empty_like(x, dtype=float)
    u = (1.0 - np.exp(log_phi)) * x
    decay = np.cumsum(-log_phi.max(axis=1) if log_phi.ndim == 2 else -log_phi)
    start, y_prev = 0, np.asarray(y0, dtype=float)
    while start < M:
        base = decay[start - 1] if start else 0.0
        stop = int(np.searchsorted(decay, base + _BLOCK_DECAY, "right"))
        stop = min(max(stop, start + 1), M)
        L = np.cumsum(log_phi[start:stop], axis=0)  # log Π Φ within the block
        y[start:stop] = np.exp(L) * (y_prev + np.cumsum(u[start:stop] * np.exp(-L), axis=0))
        y_prev = y[stop - 1]
        start = stop
    return y


def residual_batch(
    model: RobotModel,
    K: float | FloatArray,
    t: FloatArray,
    q: FloatArray,
    qd: FloatArray,
    tau: FloatArray,
    terms: tuple[FloatArray, FloatArray] | None = None,
) -> FloatArray:
    """Residual ``(N, n)`` [N·m] over a log: ``t`` (N,) [s], ``q``, ``qd``, ``tau`` (N, n)
    [rad, rad/s, N·m], validated as by :func:`sensorless.core.observer.run_observer`;
    ``terms``: ``(p, α)`` of :func:`momentum_and_alpha` if the caller has them.

    With the native core (:mod:`sensorless.core.native`) the residual is the sample-by-sample
    recursion of :class:`~sensorless.core.observer.MomentumObserver` in C++; without it,
    the blockwise closed form above (equal to rounding)."""
    Kv, t, q, qd, tau = check_log(model, K, t, q, qd, tau)
    dyn = native_dynamics(model)
    with np.errstate(over="ignore", invalid="ignore"):
        if dyn is not None:  # the native core: the per-sample recursion of MomentumObserver
            c = np.ascontiguousarray
            if terms is None:
                r = dyn.residual_batch(c(Kv), c(t), c(q), c(qd), c(tau))
            else:
                ext = native.module()
                assert ext is not None
                p, alpha = terms
                r = ext.residual_from_terms(
                    c(Kv), c(t), c(p, dtype=float), c(alpha, dtype=float), c(tau)
                )
        else:
            p, alpha = momentum_and_alpha(model, q, qd) if terms is None else terms
            r = residual_from_terms(t, p, alpha, tau, Kv)
    if not np.isfinite(r).all():
        k = int(np.flatnonzero(~np.isfinite(r).all(axis=1))[0])
        raise ResidualOverflow(k, float(t[k]))
    return r


class ResidualOverflow(ValueError):
    """The residual of :func:`residual_batch` is not finite from sample ``row`` (0-based) at
    time ``t`` [s] on: the log's numbers, or the model's, are beyond physical ones."""

    def __init__(self, row: int, t: float) -> None:
        super().__init__(
            f"the residual overflows at row {row} (t = {t!r} s): q, qd or tau there, or the"
            " model's parameters, are beyond physical values"
        )
        self.row = row
