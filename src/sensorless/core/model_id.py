"""Dynamic identification of an arm from free-motion samples: physically consistent least
squares over the joint-torque regressor, with rotor inertias and joint friction.

The model, linear in its parameters (Gautier & Khalil; Pinocchio's
``computeJointTorqueRegressor``)::

    τ = Y(q, q̇, q̈) π + diag(q̈) a + F_v q̇ + F_c tanh(q̇ / v_s) + τ_0

``π`` (10 n,): each body's standard parameters in Pinocchio's order ``[m, m c_x, m c_y,
m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]`` (joint frame, inertia about its origin); ``a``
(n,): rotor inertias reflected to the joints [kg·m²]; ``F_v``, ``F_c``, ``τ_0`` (n,):
viscous [N·m·s/rad], Coulomb [N·m] and offset [N·m] friction.

Physical consistency is a parametrization, not a check after the fact: each body's
pseudo-inertia ``J = [[Σ, h], [hᵀ, m]]`` (``Σ = ½ tr(I) 1 − I``, ``h = m c``) is positive
definite exactly when some positive mass density has those moments, which implies a positive
mass and the triangle inequalities of the rotational inertia (Wensing, Kim & Slotine 2017).
The log-Cholesky factor ``J = U Uᵀ``, ``U = e^α [[e^{d₁}, s₁₂, s₁₃, t₁], [0, e^{d₂}, s₂₃, t₂],
[0, 0, e^{d₃}, t₃], [0, 0, 0, 1]]`` (Rucker & Wensing 2022) maps all of R¹⁰ onto those
bodies, so an unconstrained nonlinear least squares (scipy's trust-region reflective, with
bounds ``a, F_v, F_c >= 0``) never leaves them: no convex solver is needed, and what comes
out can be written to a robot file as it is. The directions the samples do not excite (a
rank-deficient regressor: the base parameters are fewer than ``10 n``) are held by a small
prior towards the starting model's parameters, weighted ``prior`` relative to the data.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from scipy.optimize import least_squares

from sensorless.core.model import FloatArray
from sensorless.core.pinocchio_model import JointFriction, PinocchioModel

PARAMETER_NAMES = ("m", "m*c_x", "m*c_y", "m*c_z", "I_xx", "I_xy", "I_yy", "I_xz", "I_yz", "I_zz")
EXCITED = 1e-6  # a column direction below this share of the largest singular value is not
MAX_EVALUATIONS = 1000  # of the fit, per prior tried (it converges in 40-100 on the UR10e)
MAX_CONDITION = 1e5  # of the scaled regressor's excited part (the UR10e's logs: ~1e3)


def pseudo_inertia(pi: FloatArray) -> FloatArray:
    """The 4×4 pseudo-inertia of one body's standard parameters ``pi`` (10,) (module
    docstring's order)."""
    m, mx, my, mz, ixx, ixy, iyy, ixz, iyz, izz = pi
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    J = np.empty((4, 4))
    J[:3, :3] = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    J[:3, 3] = J[3, :3] = (mx, my, mz)
    J[3, 3] = m
    return J


def standard_from_pseudo(J: FloatArray) -> FloatArray:
    """The standard parameters (10,) of a pseudo-inertia ``J`` (4, 4) (or (..., 10) of
    (..., 4, 4))."""
    sigma = J[..., :3, :3]
    tr = np.trace(sigma, axis1=-2, axis2=-1)
    inertia = tr[..., None, None] * np.eye(3) - sigma
    return np.stack([J[..., 3, 3], J[..., 0, 3], J[..., 1, 3], J[..., 2, 3], inertia[..., 0, 0],
                     inertia[..., 0, 1], inertia[..., 1, 1], inertia[..., 0, 2],
                     inertia[..., 1, 2], inertia[..., 2, 2]], axis=-1)  # fmt: skip


# the entry of U each parameter after α sets, and whether it enters through its exponential
_ENTRIES = ((0, 0, True), (1, 1, True), (2, 2, True), (0, 1, False), (1, 2, False),
            (0, 2, False), (0, 3, False), (1, 3, False), (2, 3, False))  # fmt: skip


def _factors(theta: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``U`` (k, 4, 4) of log-Cholesky parameters ``theta`` (k, 10), and ``∂U/∂θ`` (k, 10, 4,
    4)."""
    k = len(theta)
    scale = np.exp(theta[:, 0])
    U = np.zeros((k, 4, 4))
    dU = np.zeros((k, 10, 4, 4))
    U[:, 3, 3] = 1.0
    for p, (i, j, exponential) in enumerate(_ENTRIES, start=1):
        U[:, i, j] = np.exp(theta[:, p]) if exponential else theta[:, p]
        dU[:, p, i, j] = U[:, i, j] if exponential else 1.0
    U *= scale[:, None, None]
    dU *= scale[:, None, None, None]
    dU[:, 0] = U  # ∂U/∂α = U
    return U, dU


def standard_and_jacobian(theta: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Standard parameters (k, 10) of log-Cholesky parameters ``theta`` (k, 10) and their
    Jacobian (k, 10, 10) ``∂π/∂θ`` (``J = U Uᵀ``: ``∂J = ∂U Uᵀ + U ∂Uᵀ``, and ``π`` is linear
    in ``J``)."""
    U, dU = _factors(np.atleast_2d(theta))
    Ut = np.swapaxes(U, -1, -2)
    dJ = dU @ Ut[:, None] + U[:, None] @ np.swapaxes(dU, -1, -2)
    return standard_from_pseudo(U @ Ut), np.swapaxes(standard_from_pseudo(dJ), -1, -2)


def standard_from_log_cholesky(theta: FloatArray) -> FloatArray:
    """Standard parameters (10,) of log-Cholesky parameters ``theta`` (10,): always a body
    some positive density can have."""
    return standard_and_jacobian(np.asarray(theta, dtype=float)[None])[0][0]


def log_cholesky_from_standard(pi: FloatArray) -> FloatArray:
    """The log-Cholesky parameters (10,) of standard parameters ``pi`` (10,);
    ``ValueError`` if their pseudo-inertia is not positive definite (no such body)."""
    J = pseudo_inertia(np.asarray(pi, dtype=float))
    P = np.eye(4)[::-1]  # J = U Uᵀ with U upper triangular: the Cholesky factor of P J P
    try:
        L = np.linalg.cholesky(P @ J @ P)
    except np.linalg.LinAlgError:
        raise ValueError(f"standard parameters {np.round(pi, 6).tolist()} are no body: their"
                         " pseudo-inertia is not positive definite") from None  # fmt: skip
    U = P @ L @ P
    alpha = np.log(U[3, 3])
    U = U / U[3, 3]
    return np.array([alpha, np.log(U[0, 0]), np.log(U[1, 1]), np.log(U[2, 2]),
                     U[0, 1], U[1, 2], U[0, 2], U[0, 3], U[1, 3], U[2, 3]])  # fmt: skip


def regressor(model: PinocchioModel, q: FloatArray, qd: FloatArray, qdd: FloatArray) -> FloatArray:
    """The rigid-body regressor ``Y`` ``(N, n, 10 n)`` of samples ``q``, ``qd`` (N, n) [rad,
    rad/s] and ``qdd`` (N, n) [rad/s²]: ``Y[k] @ π`` is the joint torque (N·m) of sample k."""
    out = np.empty((len(q), model.n, 10 * model.n))
    for k in range(len(q)):
        out[k] = pin.computeJointTorqueRegressor(model.model, model.data, q[k], qd[k], qdd[k])
    return out


FRICTION_LAWS = ("coulomb", "asymmetric", "load", "stribeck", "load_stribeck")
"""A joint's friction candidates, each the :class:`JointFriction` terms it fits: ``coulomb``
(viscous + Coulomb), ``asymmetric`` (+ offset: the two directions' levels differ),
``load`` (+ the Coulomb level growing by ``F_l |g_i(q)|``), ``stribeck`` (+ the level
raised near zero speed, ``F_s exp(−(q̇/v_st)²)``), ``load_stribeck`` (both)."""
_LAW_TERMS = {
    "coulomb": ("viscous", "coulomb"),
    "asymmetric": ("viscous", "coulomb", "offset"),
    "load": ("viscous", "coulomb", "offset", "load"),
    "stribeck": ("viscous", "coulomb", "offset", "stribeck"),
    "load_stribeck": ("viscous", "coulomb", "offset", "load", "stribeck"),
}
_NONNEGATIVE = ("viscous", "coulomb", "load", "stribeck")


@dataclass(frozen=True)
class FrictionLaw:
    """One joint's friction candidate: ``kind`` of :data:`FRICTION_LAWS` and, for the
    Stribeck kinds, its velocity width ``stribeck_velocity`` [rad/s] (fixed: the fit stays
    linear in the friction)."""

    kind: str = "asymmetric"
    stribeck_velocity: float = 0.1

    def __post_init__(self) -> None:
        if self.kind not in _LAW_TERMS:
            raise ValueError(f"FrictionLaw.kind = {self.kind!r}: expected one of {FRICTION_LAWS}")
        v = self.stribeck_velocity
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"FrictionLaw.stribeck_velocity must be > 0 rad/s, got {v!r}")

    @property
    def terms(self) -> tuple[str, ...]:
        """The :class:`JointFriction` terms this law fits."""
        return _LAW_TERMS[self.kind]

    @property
    def name(self) -> str:
        """``kind``, with the Stribeck width where it has one (``stribeck@0.05``)."""
        return f"{self.kind}@{self.stribeck_velocity:g}" if "stribeck" in self.kind else self.kind


@dataclass(frozen=True)
class FrictionSignals:
    """The friction law's nonlinear signals of a log, low-passed as its torque is (parallel
    filtering: the smooth sign ``tanh(q̇/v_s)`` steps at every reversal, and a filtered
    torque against an unfiltered step would read as friction near zero speed): ``sign``
    (N, n) and, per Stribeck width ``v`` [rad/s], ``bumps[v]`` = ``exp(−(q̇/v)²) tanh(q̇/v_s)``
    (N, n), each computed from the raw ``q̇`` and then filtered."""

    sign: FloatArray
    bumps: dict[float, FloatArray]

    def take(self, index: Any) -> FrictionSignals:
        """The signals of samples ``index`` (a slice or an index array)."""
        return FrictionSignals(self.sign[index], {v: b[index] for v, b in self.bumps.items()})

    @staticmethod
    def stack(parts: Sequence[FrictionSignals]) -> FrictionSignals:
        """Samples of several logs, one after the other."""
        bumps = {v: np.vstack([p.bumps[v] for p in parts]) for v in parts[0].bumps}
        return FrictionSignals(np.vstack([p.sign for p in parts]), bumps)


def _signals(qd: FloatArray, v_s: float, signals: FrictionSignals | None):
    if signals is not None:
        return signals.sign, lambda v: signals.bumps[v]
    sign = np.tanh(qd / v_s)
    return sign, lambda v: np.exp(-((qd / v) ** 2)) * sign


def friction_columns(
    qd: FloatArray,
    load: FloatArray,
    laws: Sequence[FrictionLaw],
    v_s: float,
    signals: FrictionSignals | None = None,
) -> tuple[FloatArray, list[tuple[int, str]]]:
    """The friction columns ``(N, n, k)`` of samples ``qd`` [rad/s] and gravity loads
    ``load`` = ``|g(q)|`` [N·m] (each (N, n)) under per-joint ``laws``, and what each column
    is: ``(joint, term)``; with ``signals``, their filtered nonlinear signals."""
    N, n = qd.shape
    sign, bump = _signals(qd, v_s, signals)
    labels = [(j, t) for j, law in enumerate(laws) for t in law.terms]
    out = np.zeros((N, n, len(labels)))
    for k, (j, term) in enumerate(labels):
        if term == "viscous":
            col = qd[:, j]
        elif term == "coulomb":
            col = sign[:, j]
        elif term == "offset":
            col = np.ones(N)
        elif term == "load":
            col = load[:, j] * sign[:, j]
        else:
            col = bump(laws[j].stribeck_velocity)[:, j]
        out[:, j, k] = col
    return out, labels


def friction_of(
    values: FloatArray, labels: list[tuple[int, str]], laws: Sequence[FrictionLaw], v_s: float
) -> JointFriction:
    """The :class:`JointFriction` of fitted friction ``values`` (k,) with ``labels``."""
    n = len(laws)
    got = {t: np.zeros(n) for t in ("viscous", "coulomb", "offset", "load", "stribeck")}
    for v, (j, term) in zip(values, labels, strict=True):
        got[term][j] = v
    strib = any("stribeck" in law.kind for law in laws)
    tup = lambda a: tuple(float(x) for x in a)  # noqa: E731
    return JointFriction(
        viscous=tup(np.maximum(got["viscous"], 0.0)),
        coulomb=tup(np.maximum(got["coulomb"], 0.0)),
        offset=tup(got["offset"]),
        smooth_velocity=v_s,
        load=tup(np.maximum(got["load"], 0.0)) if got["load"].any() else (),
        stribeck=tup(np.maximum(got["stribeck"], 0.0)) if strib else (),
        stribeck_velocity=tup(law.stribeck_velocity for law in laws) if strib else (),
    )


@dataclass(frozen=True)
class Identified:
    """What :func:`identify` found.

    Attributes
    ----------
    standard : (n, 10) — each body's standard parameters (module docstring's order)
    armature : (n,) [kg·m²]
    friction : the joints' friction as the product's law (:class:`JointFriction`)
    laws : (n,) — each joint's :class:`FrictionLaw`
    gain_scale : (n,) — the drive gains found, relative to the input's (1 without a payload
        log to fix them)
    rms_nm : (n,) — RMS of the torque prediction error on the samples it was fit to [N·m]
    condition : float — condition number of the regressor's excited part (columns scaled)
    unexcited : tuple of str — ``"joint k: m*c_x"``-style names of the standard parameters
        that no excited direction reaches (held by the prior)
    prior : float — the prior's weight the fit converged with (``prior``, else ×10, ×100)
    """

    standard: FloatArray
    armature: FloatArray
    friction: JointFriction
    laws: tuple[FrictionLaw, ...]
    gain_scale: FloatArray
    rms_nm: FloatArray
    condition: float
    unexcited: tuple[str, ...]
    prior: float

    @property
    def viscous(self) -> FloatArray:
        """``F_v`` (n,) [N·m·s/rad]."""
        return np.asarray(self.friction.viscous)

    @property
    def coulomb(self) -> FloatArray:
        """``F_c`` (n,) [N·m]."""
        return np.asarray(self.friction.coulomb)

    @property
    def offset(self) -> FloatArray:
        """``τ_0`` (n,) [N·m]."""
        return np.asarray(self.friction.offset)

    def body_model(self, model: PinocchioModel) -> pin.Model:
        """A copy of ``model``'s Pinocchio model with the identified bodies and rotor
        inertias."""
        out = model.model.copy()
        for j, pi in enumerate(self.standard, start=1):
            out.inertias[j] = pin.Inertia.FromDynamicParameters(np.asarray(pi, dtype=float))
        out.armature = np.asarray(self.armature, dtype=float)
        return out

    def predict(
        self,
        model: PinocchioModel,
        q: FloatArray,
        qd: FloatArray,
        qdd: FloatArray,
        signals: FrictionSignals | None = None,
    ) -> FloatArray:
        """Joint torques ``(N, n)`` [N·m] this model predicts for samples (N, n) (``model``
        gives the kinematics; its friction's load is the identified bodies' ``g(q)``; with
        ``signals``, the friction's filtered signals, as it was fit)."""
        Y = regressor(model, q, qd, qdd)
        tau = np.einsum("kij,j->ki", Y, self.standard.ravel()) + qdd * self.armature
        load = gravity(self.body_model(model), q) if self.friction.load_dependent else None
        return tau + friction_torque(self.friction, qd, load, signals)


def friction_torque(
    fr: JointFriction,
    qd: FloatArray,
    load: FloatArray | None,
    signals: FrictionSignals | None = None,
) -> FloatArray:
    """``fr``'s torque ``(N, n)`` [N·m] at ``qd`` with gravity ``load`` = ``g(q)`` (N, n);
    with ``signals``, its sign and Stribeck terms are the filtered ones (what a filtered
    torque is compared with)."""
    if signals is None:
        return fr.torque(qd, load)
    n = qd.shape[1]
    sign, bump = _signals(qd, fr.smooth_velocity, signals)
    s = np.asarray(fr.scale, dtype=float) if fr.scale else np.ones(n)
    level = np.asarray(fr.coulomb, dtype=float) * sign
    if fr.load_dependent:
        assert load is not None
        level = level + np.asarray(fr.load, dtype=float) * np.abs(load) * sign
    for j, (f_s, v) in enumerate(zip(fr.stribeck, fr.stribeck_velocity, strict=True)):
        level[:, j] += f_s * bump(v)[:, j]
    offset = np.asarray(fr.offset or (0.0,) * n, dtype=float)
    return s * (np.asarray(fr.viscous, dtype=float) * qd + level + offset)


def gravity(model: pin.Model, q: FloatArray) -> FloatArray:
    """``g(q)`` ``(N, n)`` [N·m] of a Pinocchio model at samples ``q`` (N, n) [rad]."""
    data = model.createData()
    return np.array([pin.computeGeneralizedGravity(model, data, x) for x in q])


def identify(
    model: PinocchioModel,
    q: FloatArray,
    qd: FloatArray,
    qdd: FloatArray,
    tau: FloatArray,
    smooth_velocity: float = 0.01,
    prior: float = 3e-3,
    weighted: bool = True,
    laws: Sequence[FrictionLaw] | None = None,
    max_condition: float = MAX_CONDITION,
    signals: FrictionSignals | None = None,
) -> Identified:
    """Physically consistent estimates (module docstring) from free-motion samples ``q``,
    ``qd``, ``qdd``, ``tau`` (N, n) [rad, rad/s, rad/s², N·m], started from ``model``'s own
    parameters. ``weighted``: each joint's rows scaled by the inverse of its residual's
    standard deviation after an ordinary least-squares pass (Gautier's weighted least
    squares: a joint with more noise counts less). ``prior`` > 0: weight of the pull towards
    the starting parameters, relative to the data's scale. ``laws``: each joint's friction
    (default: ``asymmetric``); ``signals``: the friction's filtered signals (parallel
    filtering, :class:`FrictionSignals`; default: computed from ``qd``). A
    regressor whose excited part has a condition number over ``max_condition``, or that
    leaves a friction or rotor parameter unexcited, raises ``ValueError`` saying what to
    record."""
    n = model.n
    laws = tuple(laws) if laws is not None else (FrictionLaw(),) * n
    if len(laws) != n:
        raise ValueError(f"laws must have {n} entries (one per joint), got {len(laws)}")
    q, qd, qdd, tau = (np.asarray(a, dtype=float) for a in (q, qd, qdd, tau))
    for name, arr in (("q", q), ("qd", qd), ("qdd", qdd), ("tau", tau)):
        if arr.ndim != 2 or arr.shape[1] != n or len(arr) != len(q):
            raise ValueError(f"{name} must have shape ({len(q)}, {n}), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} must be finite")
    Y = regressor(model, q, qd, qdd)
    needs_load = any("load" in law.kind for law in laws)
    load = np.abs(gravity(model.model, q)) if needs_load else np.zeros_like(q)
    fit = _fit(model, Y, q, qd, qdd, tau, load, laws, smooth_velocity, prior, weighted,
               max_condition, signals)  # fmt: skip
    if needs_load:  # the load of the identified bodies (one pass: the observer's, to the
        # change of the bodies between the passes)
        first = fit[0]
        load = np.abs(gravity(first.body_model(model), q))
        fit = _fit(model, Y, q, qd, qdd, tau, load, laws, smooth_velocity, prior, weighted,
                   max_condition, signals, start=fit[1])  # fmt: skip
    return fit[0]


def _fit(
    model: PinocchioModel,
    Y: FloatArray,
    q: FloatArray,
    qd: FloatArray,
    qdd: FloatArray,
    tau: FloatArray,
    load: FloatArray,
    laws: tuple[FrictionLaw, ...],
    v_s: float,
    prior: float,
    weighted: bool,
    max_condition: float,
    signals: FrictionSignals | None,
    start: FloatArray | None = None,
) -> tuple[Identified, FloatArray]:
    """One physically consistent fit (:func:`identify`), and its solution vector."""
    n, N = model.n, len(q)
    eye = np.eye(n)
    fcols, labels = friction_columns(qd, load, laws, v_s, signals)
    blocks = [Y, qdd[:, :, None] * eye, fcols]
    y = tau.ravel()
    Phi = np.concatenate(blocks, axis=2).reshape(N * n, -1)
    n_par = Phi.shape[1]
    n_fr = len(labels)
    if N * n < n_par:
        raise ValueError(f"{N} samples cannot fix {n_par} parameters: record more")
    beta0, *_ = np.linalg.lstsq(Phi, y, rcond=None)
    w = np.ones(n)
    if weighted:
        sigma = np.sqrt(np.mean((Phi @ beta0 - y).reshape(-1, n) ** 2, axis=0))
        w = 1.0 / np.maximum(sigma, 1e-9 * max(float(sigma.max()), 1e-12))
    Phi_w, y_w = Phi * np.tile(w, N)[:, None], y * np.tile(w, N)
    scale = np.linalg.norm(Phi_w, axis=0)
    scale[scale == 0] = 1.0
    # the rows shrink to a square factor R (RᵀR = AᵀA, from the scaled Gram matrix's
    # eigendecomposition: cheaper than a QR of the rows, and rank-deficient A is fine), with
    # b such that |R β − b|² = |A β − y|² − const
    A = Phi_w / scale
    lam, V = np.linalg.eigh(A.T @ A)
    order = np.argsort(lam)[::-1]
    lam, V = np.maximum(lam[order], 0.0), V[:, order]
    sv, Vt = np.sqrt(lam), V.T
    R = sv[:, None] * Vt
    proj = Vt @ (A.T @ y_w)
    # directions below √eps of the largest are the Gram matrix's rounding: no data there
    b = np.divide(
        proj, sv, out=np.zeros_like(proj), where=sv > np.sqrt(np.finfo(float).eps) * sv[0]
    )
    excited = sv > EXCITED * sv[0]
    condition = float(sv[0] / sv[excited][-1])
    reach = np.abs(Vt[excited]).max(axis=0)  # how much an excited direction moves each column
    names = [f"joint {j + 1}: {p}" for j in range(n) for p in PARAMETER_NAMES]
    names += [f"joint {j + 1}: armature" for j in range(n)]
    names += [f"joint {j + 1}: friction {t}" for j, t in labels]
    unexcited = tuple(nm for nm, r in zip(names, reach, strict=True) if r < 1e-3)
    blind = [nm for nm in unexcited if ": m" not in nm and ": I_" not in nm]
    if blind:
        raise ValueError(
            f"the logs do not excite {blind[0]} (and {len(blind) - 1} more beyond the bodies):"
            " record motions where every joint moves both ways, at several speeds"
        )
    if condition > max_condition:
        raise ValueError(
            f"the regressor's condition number is {condition:.3g}, over the limit"
            f" {max_condition:.3g}: the logs excite the dynamics too little to tell the"
            " parameters apart; record exciting trajectories (every joint, several speeds and"
            " accelerations, e.g. Fourier series)"
        )

    start_pi = np.concatenate([model.model.inertias[j].toDynamicParameters()
                               for j in range(1, n + 1)])  # fmt: skip
    theta0 = np.concatenate([log_cholesky_from_standard(start_pi[10 * j : 10 * j + 10]
                             + np.r_[0.0, 0.0, 0.0, 0.0, 1e-6, 0.0, 1e-6, 0.0, 0.0, 1e-6])
                             for j in range(n)])  # fmt: skip
    p = 10 * n
    x0 = np.concatenate([theta0, beta0[p:]])
    nonneg = np.zeros(n_par - p, dtype=bool)
    nonneg[:n] = True  # rotor inertias
    nonneg[n : n + n_fr] = [t in _NONNEGATIVE for _, t in labels]
    x0[p:][nonneg] = np.maximum(x0[p:][nonneg], 1e-2)  # trf crawls from a bound
    if start is not None:
        x0 = start.copy()
    lo = np.r_[np.full(p, -np.inf), np.where(nonneg, 0.0, -np.inf)]
    weight = 0.0  # set per attempt below

    def beta(x: FloatArray) -> tuple[FloatArray, FloatArray]:
        pi, dpi = standard_and_jacobian(x[:p].reshape(n, 10))
        return np.concatenate([pi.ravel(), x[p:]]), dpi

    def residual(x: FloatArray) -> FloatArray:
        return np.concatenate([R @ (beta(x)[0] * scale) - b, weight * (x[:p] - theta0)])

    Rs = R * scale

    def jacobian(x: FloatArray) -> FloatArray:
        dbeta = np.zeros((n_par, n_par))
        for j, block in enumerate(beta(x)[1]):
            dbeta[10 * j : 10 * j + 10, 10 * j : 10 * j + 10] = block
        dbeta[p:, p:] = np.eye(n_par - p)
        prior_rows = np.hstack([weight * np.eye(p), np.zeros((p, n_par - p))])
        return np.vstack([Rs @ dbeta, prior_rows])

    for used in (prior, 10 * prior, 100 * prior):  # a stronger pull where the fit crawls
        weight = np.sqrt(used) * float(np.linalg.norm(b)) / np.sqrt(p)
        sol = least_squares(residual, x0, jac=jacobian, bounds=(lo, np.full_like(lo, np.inf)),
                            method="trf", x_scale="jac", max_nfev=MAX_EVALUATIONS)  # fmt: skip
        if sol.success:
            break
    else:
        raise ValueError(
            f"the fit did not converge in {MAX_EVALUATIONS} evaluations, even with prior ="
            f" {100 * prior:g}: the logs leave the model too free (record more exciting"
            " trajectories)"
        )
    est = beta(sol.x)[0]
    fr = est[p + n :]
    rms = np.sqrt(np.mean((Phi @ est - y).reshape(N, n) ** 2, axis=0))
    ident = Identified(
        standard=est[:p].reshape(n, 10), armature=est[p : p + n],
        friction=friction_of(fr, labels, laws, v_s), laws=laws, gain_scale=np.ones(n),
        rms_nm=rms, condition=condition, unexcited=unexcited, prior=used,
    )  # fmt: skip
    return ident, sol.x


def point_mass(mass: float, com: FloatArray) -> FloatArray:
    """Standard parameters (10,) of a point ``mass`` [kg] at ``com`` (3,) [m] (module
    docstring's order; inertia about the frame's origin)."""
    c = np.asarray(com, dtype=float)
    inertia = mass * (np.dot(c, c) * np.eye(3) - np.outer(c, c))
    return np.r_[mass, mass * c, inertia[0, 0], inertia[0, 1], inertia[1, 1], inertia[0, 2],
                 inertia[1, 2], inertia[2, 2]]  # fmt: skip


@dataclass(frozen=True)
class DriveGains:
    """What :func:`drive_gains` found: ``scale`` (n,) — the true gains over the assumed ones
    [-]; ``com`` (3,) — the payload's centre of mass in the last link's frame [m] (given or
    fitted); ``rms_nm`` (n,) — the payload log's torque error after the fit [N·m];
    ``spread`` (n,) — (max − min) / mean of ``scale`` over the log's :data:`GAIN_BLOCKS`
    blocks of time fitted alone [-]: how well the log fixes each gain."""

    scale: FloatArray
    com: FloatArray
    rms_nm: FloatArray
    spread: FloatArray


def drive_gains(
    predicted: FloatArray,
    tau: FloatArray,
    Y_last: FloatArray,
    mass: float,
    com: FloatArray | None = None,
) -> DriveGains:
    """Drive gains from a log with a payload of known ``mass`` [kg] at the last link.

    ``predicted`` (N, n) [N·m] is what the arm's model, identified without the payload in the
    units of the assumed gains, predicts for this log's motion; ``tau`` (N, n) the log's
    torque in those units; ``Y_last`` (N, n, 10) the last link's regressor columns. With the
    true gains ``κ_i`` times the assumed ones, the model predicts ``τ_true / κ`` and the log
    reads ``(τ_true + Y_last π_p) / κ``, so per joint ``τ_i − τ̂_i = Y_last,i π_p(c) / κ_i``:
    a payload a point mass at ``com`` (fitted, from the link's origin, where not given). The
    known mass fixes the scale the free-motion logs leave open. Each of :data:`GAIN_BLOCKS`
    blocks of the samples is fitted alone too, for ``spread``."""
    resid_all = np.asarray(tau, dtype=float) - np.asarray(predicted, dtype=float)
    scale, c, rms = _gain_fit(resid_all, Y_last, mass, com)
    edges = np.linspace(0, len(resid_all), GAIN_BLOCKS + 1).round().astype(int)
    blocks = np.array([_gain_fit(resid_all[a:b], Y_last[a:b], mass, com)[0]
                       for a, b in itertools.pairwise(edges)])  # fmt: skip
    spread = (blocks.max(axis=0) - blocks.min(axis=0)) / np.abs(blocks.mean(axis=0))
    torque = Y_last @ point_mass(mass, c)
    unseen = np.sqrt(np.mean(torque**2, axis=0)) < 1e-3 * max(float(np.abs(torque).max()), 1e-12)
    spread[unseen] = np.inf  # a joint the payload exerts no torque on: its gain is not fixed
    return DriveGains(scale=scale, com=c, rms_nm=rms, spread=spread)


GAIN_BLOCKS = 4  # blocks of a payload log fitted alone: the gains' spread


def _gain_fit(
    resid: FloatArray, Y_last: FloatArray, mass: float, com: FloatArray | None
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``(scale, com, rms)`` of :func:`drive_gains` over these samples."""
    n = resid.shape[1]

    def model_of(x: FloatArray) -> tuple[FloatArray, FloatArray]:
        c = x[n:] if com is None else np.asarray(com, dtype=float)
        return x[:n], Y_last @ point_mass(mass, c)

    def residual(x: FloatArray) -> FloatArray:
        inv, torque = model_of(x)
        return (resid - torque * inv).ravel()

    x0 = np.r_[np.ones(n), np.zeros(0 if com is not None else 3)]
    sol = least_squares(residual, x0, method="trf", x_scale="jac")
    inv, torque = model_of(sol.x)
    if np.any(inv <= 0):
        raise ValueError(
            f"the payload log gives drive gains of the wrong sign ({np.round(1 / inv, 4)} ×"
            " the input's): the payload's torque is not in its currents as the mass says"
        )
    c = sol.x[n:] if com is None else np.asarray(com, dtype=float)
    rms = np.sqrt(np.mean((resid - torque * inv) ** 2, axis=0))
    return 1.0 / inv, c, rms
