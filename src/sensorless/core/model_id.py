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

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.optimize import least_squares

from sensorless.core.model import FloatArray
from sensorless.core.pinocchio_model import PinocchioModel

PARAMETER_NAMES = ("m", "m*c_x", "m*c_y", "m*c_z", "I_xx", "I_xy", "I_yy", "I_xz", "I_yz", "I_zz")
EXCITED = 1e-6  # a column direction below this share of the largest singular value is not
MAX_EVALUATIONS = 1000  # of the fit, per prior tried (it converges in 40-100 on the UR10e)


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


@dataclass(frozen=True)
class Identified:
    """What :func:`identify` found.

    Attributes
    ----------
    standard : (n, 10) — each body's standard parameters (module docstring's order)
    armature : (n,) [kg·m²];  viscous, coulomb, offset : (n,) — friction [N·m·s/rad, N·m, N·m]
    rms_nm : (n,) — RMS of the torque prediction error on the samples it was fit to [N·m]
    condition : float — condition number of the regressor's excited part (columns scaled)
    unexcited : tuple of str — ``"joint k: m*c_x"``-style names of the standard parameters
        that no excited direction reaches (held by the prior)
    smooth_velocity : float — ``v_s`` [rad/s] of the Coulomb term it was fit with
    prior : float — the prior's weight the fit converged with (``prior``, else ×10, ×100)
    """

    standard: FloatArray
    armature: FloatArray
    viscous: FloatArray
    coulomb: FloatArray
    offset: FloatArray
    rms_nm: FloatArray
    condition: float
    unexcited: tuple[str, ...]
    prior: float
    smooth_velocity: float

    def predict(
        self, model: PinocchioModel, q: FloatArray, qd: FloatArray, qdd: FloatArray
    ) -> FloatArray:
        """Joint torques ``(N, n)`` [N·m] this model predicts for samples (N, n)."""
        Y = regressor(model, q, qd, qdd)
        tau = np.einsum("kij,j->ki", Y, self.standard.ravel()) + qdd * self.armature
        sign = np.tanh(qd / self.smooth_velocity)
        return tau + self.viscous * qd + self.coulomb * sign + self.offset


def _columns(Y: FloatArray, qd: FloatArray, qdd: FloatArray, v_s: float) -> FloatArray:
    """All columns of the linear model ``(N n, 14 n)``: rigid body, armature, friction."""
    N, n, _ = Y.shape
    eye = np.eye(n)
    extra = [qdd[:, :, None] * eye, qd[:, :, None] * eye,
             np.tanh(qd / v_s)[:, :, None] * eye, np.broadcast_to(eye, (N, n, n))]  # fmt: skip
    return np.concatenate([Y, *extra], axis=2).reshape(N * n, -1)


def identify(
    model: PinocchioModel,
    q: FloatArray,
    qd: FloatArray,
    qdd: FloatArray,
    tau: FloatArray,
    smooth_velocity: float = 0.01,
    prior: float = 3e-3,
    weighted: bool = True,
) -> Identified:
    """Physically consistent estimates (module docstring) from free-motion samples ``q``,
    ``qd``, ``qdd``, ``tau`` (N, n) [rad, rad/s, rad/s², N·m], started from ``model``'s own
    parameters. ``weighted``: each joint's rows scaled by the inverse of its residual's
    standard deviation after an ordinary least-squares pass (Gautier's weighted least
    squares: a joint with more noise counts less). ``prior`` > 0: weight of the pull towards
    the starting parameters, relative to the data's scale."""
    n = model.n
    q, qd, qdd, tau = (np.asarray(a, dtype=float) for a in (q, qd, qdd, tau))
    for name, arr in (("q", q), ("qd", qd), ("qdd", qdd), ("tau", tau)):
        if arr.ndim != 2 or arr.shape[1] != n or len(arr) != len(q):
            raise ValueError(f"{name} must have shape ({len(q)}, {n}), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} must be finite")
    if len(q) * n < 14 * n:
        raise ValueError(f"{len(q)} samples cannot fix {14 * n} parameters: record more")
    Phi = _columns(regressor(model, q, qd, qdd), qd, qdd, smooth_velocity)
    y = tau.ravel()
    beta0, *_ = np.linalg.lstsq(Phi, y, rcond=None)
    w = np.ones(n)
    if weighted:
        sigma = np.sqrt(np.mean((Phi @ beta0 - y).reshape(-1, n) ** 2, axis=0))
        w = 1.0 / np.maximum(sigma, 1e-9 * max(float(sigma.max()), 1e-12))
    Phi_w, y_w = Phi * np.tile(w, len(q))[:, None], y * np.tile(w, len(q))
    scale = np.linalg.norm(Phi_w, axis=0)
    scale[scale == 0] = 1.0
    Q, R = np.linalg.qr(Phi_w / scale, mode="reduced")  # one QR: the fit's rows shrink to 14 n
    b = Q.T @ y_w
    sv = np.linalg.svd(R, compute_uv=False)
    excited = sv > EXCITED * sv[0]
    condition = float(sv[0] / sv[excited][-1])
    _, _, Vt = np.linalg.svd(R)
    reach = np.abs(Vt[excited]).max(axis=0)  # how much an excited direction moves each column
    names = [f"joint {j + 1}: {p}" for j in range(n) for p in PARAMETER_NAMES]
    unexcited = tuple(nm for nm, r in zip(names, reach[: 10 * n], strict=True) if r < 1e-3)

    start = np.concatenate([model.model.inertias[j].toDynamicParameters()
                            for j in range(1, n + 1)])  # fmt: skip
    theta0 = np.concatenate([log_cholesky_from_standard(start[10 * j : 10 * j + 10]
                             + np.r_[0.0, 0.0, 0.0, 0.0, 1e-6, 0.0, 1e-6, 0.0, 0.0, 1e-6])
                             for j in range(n)])  # fmt: skip
    arm0 = np.asarray(model.model.armature, dtype=float)
    x0 = np.concatenate([theta0, arm0, np.zeros(3 * n)])
    weight = 0.0  # set per attempt below

    def beta(x: FloatArray) -> tuple[FloatArray, FloatArray]:
        pi, dpi = standard_and_jacobian(x[: 10 * n].reshape(n, 10))
        return np.concatenate([pi.ravel(), x[10 * n :]]), dpi

    def residual(x: FloatArray) -> FloatArray:
        return np.concatenate([R @ (beta(x)[0] * scale) - b, weight * (x[: 10 * n] - theta0)])

    Rs = R * scale

    def jacobian(x: FloatArray) -> FloatArray:
        dbeta = np.zeros((14 * n, 14 * n))
        for j, block in enumerate(beta(x)[1]):
            dbeta[10 * j : 10 * j + 10, 10 * j : 10 * j + 10] = block
        dbeta[10 * n :, 10 * n :] = np.eye(4 * n)
        prior_rows = np.hstack([weight * np.eye(10 * n), np.zeros((10 * n, 4 * n))])
        return np.vstack([Rs @ dbeta, prior_rows])

    lo = np.r_[np.full(10 * n, -np.inf), np.zeros(3 * n), np.full(n, -np.inf)]
    # rotor inertias and friction start at the ordinary fit, inside their bounds (trf's
    # scaling slows a variable that starts on its bound to a crawl)
    x0[10 * n :] = beta0[10 * n :]
    x0[10 * n : 13 * n] = np.maximum(x0[10 * n : 13 * n], 1e-2)
    for used in (prior, 10 * prior, 100 * prior):  # a stronger pull where the fit crawls
        weight = np.sqrt(used) * float(np.linalg.norm(b)) / np.sqrt(10 * n)
        fit = least_squares(residual, x0, jac=jacobian, bounds=(lo, np.full_like(lo, np.inf)),
                            method="trf", x_scale="jac", max_nfev=MAX_EVALUATIONS)  # fmt: skip
        if fit.success:
            break
    else:
        raise ValueError(
            f"the fit did not converge in {MAX_EVALUATIONS} evaluations, even with prior ="
            f" {100 * prior:g}: the logs leave the model too free (record more exciting"
            " trajectories)"
        )
    est = beta(fit.x)[0]
    rms = np.sqrt(np.mean((Phi @ est - y).reshape(-1, n) ** 2, axis=0))
    p = 10 * n
    return Identified(
        standard=est[:p].reshape(n, 10), armature=est[p : p + n], viscous=est[p + n : p + 2 * n],
        coulomb=est[p + 2 * n : p + 3 * n], offset=est[p + 3 * n :], rms_nm=rms,
        condition=condition, unexcited=unexcited, prior=used,
        smooth_velocity=smooth_velocity,
    )  # fmt: skip
