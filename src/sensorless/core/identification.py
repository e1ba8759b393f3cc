"""Contact identification for the planar 2R arm from the residual (eqs. 9–10).

With ``r ≈ τ_c`` (steady contact, eq. 7 at DC) and ``ᵏF = (F_x, F_y)`` the contact force in
link-``k`` frame (``x_k`` along the link):

* link 1, eq. (9): ``τ_c = (d1 F_y, 0)`` — only the product ``d1 F_y`` is identifiable;
* link 2, eq. (10): ``τ_c = (l1 s2 F_x + (l1 c2 + d2) F_y, d2 F_y)`` — two equations, three
  unknowns; one more assumption closes it:

  - end-effector contact, ``d2 = l2``: ``F_y = r2 / l2``,
    ``F_x = (r1 − (l1 c2 + l2) F_y) / (l1 s2)`` (needs ``s2 ≠ 0``);
  - tangential contact on a smooth obstacle, ``F_x ≈ 0``: ``F_y = (r1 − r2) / (l1 c2)``,
    ``d2 = r2 / F_y`` (needs ``c2 ≠ 0`` and ``F_y ≠ 0``).

Units: residual [N·m], distances [m], forces [N].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sensorless.core.model import FloatArray, check_vector
from sensorless.core.planar2r import Planar2R


class NotIdentifiable(ValueError):
    """The residual does not determine the requested quantity (a singular configuration)."""


@dataclass(frozen=True)
class Link1Contact:
    """eq. (9): ``d1_Fy`` — contact distance times normal force [N·m]."""

    d1_Fy: float


@dataclass(frozen=True)
class Link2Contact:
    """Identified link-2 contact.

    Attributes
    ----------
    d2 : float — distance of the contact point from joint 2 along link 2 [m]
    Fx, Fy : float — contact force in link-2 frame, along / normal to the link [N]
    """

    d2: float
    Fx: float
    Fy: float


def identify_link1(r: FloatArray) -> Link1Contact:
    """eq. (9) from residual ``r`` (2,) [N·m]: only ``d1 ¹F_y = r1`` is recoverable."""
    r = check_vector("r", r, 2)
    return Link1Contact(d1_Fy=float(r[0]))


def identify_link2_end_effector(
    model: Planar2R, q: FloatArray, r: FloatArray, min_sin_q2: float = 1e-3
) -> Link2Contact:
    """eq. (10) with ``d2 = l2``: both force components from ``r`` (2,) [N·m] at ``q`` (2,) [rad].

    Raises :class:`NotIdentifiable` when ``|sin q2| < min_sin_q2`` (the arm is stretched
    or folded and the force along the link does no work).
    """
    q, r = check_vector("q", q, 2), check_vector("r", r, 2)
    l1, l2 = model.link_lengths
    s2, c2 = math.sin(q[1]), math.cos(q[1])
    if abs(s2) < min_sin_q2:
        raise NotIdentifiable(
            f"end-effector force along link 2 is not identifiable: |sin q2| = {abs(s2):.2e}"
            f" < {min_sin_q2}"
        )
    Fy = r[1] / l2
    Fx = (r[0] - (l1 * c2 + l2) * Fy) / (l1 * s2)
    return Link2Contact(d2=l2, Fx=float(Fx), Fy=float(Fy))


def identify_link2_tangential(
    model: Planar2R, q: FloatArray, r: FloatArray, min_force: float = 1e-6
) -> Link2Contact:
    """eq. (10) with ``²F_x ≈ 0``: contact distance ``d2`` and normal force ``F_y``.

    Parameters
    ----------
    q : (2,) ndarray — joint position [rad]
    r : (2,) ndarray — residual in steady contact [N·m]
    min_force : float — below this ``|F_y|`` [N] the distance is not identifiable

    Raises :class:`NotIdentifiable` when ``cos q2 ≈ 0`` or the force is below ``min_force``.
    The returned ``d2`` is not clipped to ``(0, l2)``; a value outside it means the
    tangential assumption does not hold.
    """
    q, r = check_vector("q", q, 2), check_vector("r", r, 2)
    l1, _ = model.link_lengths
    c2 = math.cos(q[1])
    if abs(c2) < 1e-6:
        raise NotIdentifiable(f"tangential identification needs cos q2 != 0, got {c2:.2e}")
    Fy = (r[0] - r[1]) / (l1 * c2)
    if abs(Fy) < min_force:
        raise NotIdentifiable(f"normal force |F_y| = {abs(Fy):.2e} N below {min_force} N")
    return Link2Contact(d2=float(r[1] / Fy), Fx=0.0, Fy=float(Fy))


# ------------------------------------------------------------------ any serial arm
@dataclass(frozen=True)
class PointForce:
    """Least-squares contact force at a known point.

    Attributes
    ----------
    force : (m,) ndarray — force in the base frame [N] (m = rows of the contact Jacobian)
    residual_norm : float — ``‖J_cᵀ F − r‖`` [N·m], the part of ``r`` this point cannot explain
    rank : int — rank of ``J_cᵀ`` (``m`` when the force is fully identifiable)
    """

    force: FloatArray
    residual_norm: float
    rank: int


def identify_point_force(J_c: FloatArray, r: FloatArray, rcond: float = 1e-8) -> PointForce:
    """Force ``F`` with ``J_cᵀ F = r`` in the least-squares sense (eq. 2 inverted).

    Parameters
    ----------
    J_c : (m, n) ndarray — linear Jacobian of the contact point [m/rad] (``m`` = 2 or 3)
    r : (n,) ndarray — residual in steady contact [N·m]
    rcond : float — singular values below ``rcond · σ_max`` count as zero

    Raises :class:`NotIdentifiable` if ``J_cᵀ`` has rank ``< m``: some force directions do no
    work on any joint at this point (e.g. a contact on link 1 of a 6-joint arm, or a force
    along a line through every moving axis), and the force is not determined by ``r``.
    """
    J_c = np.asarray(J_c, dtype=float)
    if J_c.ndim != 2:
        raise ValueError(f"J_c must be a 2-D (m, n) array, got shape {J_c.shape}")
    r = check_vector("r", r, J_c.shape[1])
    m = J_c.shape[0]
    F_ls, _, rank, sv = np.linalg.lstsq(J_c.T, r, rcond=rcond)
    F = np.asarray(F_ls, dtype=float)  # float64 in, float64 out: no copy
    if rank < m:
        raise NotIdentifiable(
            f"contact force not identifiable at this point: rank J_cᵀ = {rank} < {m}"
            f" (singular values {np.round(sv, 6).tolist()})"
        )
    return PointForce(force=F, residual_norm=float(np.linalg.norm(J_c.T @ F - r)), rank=int(rank))


@dataclass(frozen=True)
class ContactLocation:
    """Result of :func:`locate_contact`.

    Attributes
    ----------
    index : int — best candidate (smallest unexplained residual)
    force : float — normal force magnitude at it [N], ``>= 0`` (pushing)
    residual_norm : float — ``‖f J_cᵀ n − r‖`` at it [N·m]
    ambiguous : tuple of int — other candidates that explain ``r`` as well (within
        ``tolerance``); non-empty means the residual does not decide between them
    """

    index: int
    force: float
    residual_norm: float
    ambiguous: tuple[int, ...]


def locate_contact(
    r: FloatArray,
    jacobians: list[FloatArray],
    normals: list[FloatArray],
    tolerance: float,
    neighbourhood: set[int] | None = None,
) -> ContactLocation:
    """Contact point among candidates, from the residual alone (no external moment).

    Each candidate ``i`` is a surface point with contact Jacobian ``J_i`` ``(m, n)`` [m/rad]
    and inward surface normal ``n_i`` ``(m,)`` (the direction a frictionless contact pushes
    the link). The force magnitude is the least-squares ``f_i = argmin ‖f J_iᵀ n_i − r‖``
    with ``f_i >= 0``; the point is the candidate with the smallest unexplained residual —
    the n-joint form of the paper's tangential assumption (eq. 10 with ``²F_x = 0``).

    Parameters
    ----------
    r : (n,) residual in steady contact [N·m]
    tolerance : float — candidates whose unexplained residual is within ``tolerance``
        [N·m] of the best are reported in ``ambiguous`` (excluding the best's
        ``neighbourhood`` indices, e.g. adjacent grid points)
    """
    if len(jacobians) != len(normals) or not jacobians:
        raise ValueError("jacobians and normals must be non-empty lists of equal length")
    if not (math.isfinite(tolerance) and tolerance >= 0):
        raise ValueError(f"tolerance must be >= 0 N·m, got {tolerance!r}")
    r = check_vector("r", r, np.asarray(jacobians[0]).shape[1])
    forces, errors = [], []
    for J, nrm in zip(jacobians, normals, strict=True):
        a = np.asarray(J, dtype=float).T @ np.asarray(nrm, dtype=float)  # τ per unit force
        aa = float(a @ a)
        f = max(float(a @ r) / aa, 0.0) if aa > 0 else 0.0  # unilateral: cannot pull
        forces.append(f)
        errors.append(float(np.linalg.norm(f * a - r)))
    best = int(np.argmin(errors))
    near = neighbourhood or set()
    ambiguous = tuple(
        i
        for i, e in enumerate(errors)
        if i != best and i not in near and e <= errors[best] + tolerance
    )
    return ContactLocation(best, forces[best], errors[best], ambiguous)


@dataclass(frozen=True)
class LocationIsolation:
    """Result of :func:`isolate_by_location`.

    Attributes
    ----------
    link : int — the link (1-based joint) whose surface explains ``r`` best
    fit : float — its unexplained residual ``min ‖f J_cᵀ n − r‖`` [N·m]
    consistent : tuple of int — every link whose best fit is within the tolerance of it
        (the residual-consistent set; more than one: the residual does not decide)
    fits : tuple of (int, float) — each link's best fit [N·m], in link order
    """

    link: int
    fit: float
    consistent: tuple[int, ...]
    fits: tuple[tuple[int, float], ...]


def isolate_by_location(
    r: FloatArray,
    candidates: dict[int, tuple[FloatArray, FloatArray]],
    tolerance: float,
) -> LocationIsolation:
    """Which link was hit, from where on the robot a frictionless contact can explain ``r``.

    Eq. (8) names the last joint whose residual is over threshold; a contact whose normal
    passes through the axes of the joints after it leaves them at zero and eq. (8) names an
    earlier link. Here every link's surface is tried instead (the residual-consistent set of
    the contact particle filter, Manuelli and Tedrake 2016, in its static, frictionless
    form): at each candidate point of link ``j``, with Jacobian ``J`` ``(3, n)`` and inward
    normal ``n``, the pushing force ``f ≥ 0`` of least ``‖f Jᵀn − r‖`` leaves that much
    unexplained; a link's fit is its best candidate's. At an edge or a vertex of a shape the
    contact normal is any direction of the cone of the faces that meet there: the candidates
    (:func:`~sensorless.core.surfaces.surface_candidates`) repeat such points once per
    face normal. (A free contact force, friction allowed, was tried too: it lets a distal link
    explain almost any residual through its joints' axes, and chose the wrong link on 4 of 10
    test hits against 1 of 10 for the normal force.)

    Parameters
    ----------
    r : (n,) — residual in quasi-static contact [N·m]
    candidates : link → (Jacobians ``(k, 3, n)`` [m/rad], inward normals ``(k, 3)``)
    tolerance : float — links within this [N·m] of the best fit are consistent too
    """
    if not candidates:
        raise ValueError("candidates must name at least one link")
    if not (math.isfinite(tolerance) and tolerance >= 0):
        raise ValueError(f"tolerance must be >= 0 N·m, got {tolerance!r}")
    fits = []
    for link in sorted(candidates):
        J, N = candidates[link]
        r = check_vector("r", r, np.asarray(J).shape[2])
        a = np.einsum("kij,ki->kj", J, N)  # joint torque per unit normal force, (k, n)
        aa = np.einsum("kj,kj->k", a, a)
        f = np.where(aa > 0, np.maximum(a @ r, 0.0) / np.where(aa > 0, aa, 1.0), 0.0)
        err = np.linalg.norm(f[:, None] * a - r[None, :], axis=1)
        fits.append((link, float(err.min())))
    best_link, best = min(fits, key=lambda x: (x[1], -x[0]))
    consistent = tuple(j for j, e in fits if e <= best + tolerance)
    return LocationIsolation(best_link, best, consistent, tuple(fits))
