"""Contact-location candidates on a URDF arm's collision geometry: points and outward
normals sampled over each link's shapes (spheres, cylinders, boxes, meshes through the
collision library Pinocchio reads them with), their joint placements and point Jacobians
(:func:`candidate_jacobians`, what the location isolation and the hit placement use)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from sensorless.core.model import FloatArray, check_scalar
from sensorless.core.pinocchio_model import PinocchioModel
from sensorless.core.urdf import package_dirs


@dataclass(frozen=True)
class SurfaceCandidates:
    """Candidate contact points on one link's collision geometry.

    Attributes
    ----------
    joint : int — 1-based joint that moves the link (Pinocchio joint index)
    points : (k, 3) ndarray — points in that joint's frame [m]
    normals : (k, 3) ndarray — unit inward normals in that frame: the direction a
        frictionless contact pushes the link
    """

    joint: int
    points: FloatArray
    normals: FloatArray


def _sphere_points(radius: float, spacing: float) -> tuple[FloatArray, FloatArray]:
    k = max(8, math.ceil(4.0 * math.pi * radius**2 / spacing**2))
    i = np.arange(k) + 0.5
    z = 1.0 - 2.0 * i / k  # Fibonacci lattice: near-uniform points
    phi = math.pi * (1.0 + math.sqrt(5.0)) * i
    u = np.column_stack([np.sqrt(1 - z**2) * np.cos(phi), np.sqrt(1 - z**2) * np.sin(phi), z])
    return radius * u, u


def _cylinder_points(
    radius: float, half_length: float, spacing: float
) -> tuple[FloatArray, FloatArray]:
    n_t = max(8, math.ceil(2.0 * math.pi * radius / spacing))
    n_z = max(2, math.ceil(2.0 * half_length / spacing) + 1)
    th, z = np.meshgrid(np.linspace(0, 2 * math.pi, n_t, endpoint=False), np.linspace(-1, 1, n_z))
    u = np.column_stack([np.cos(th.ravel()), np.sin(th.ravel()), np.zeros(th.size)])
    pts = [np.column_stack([radius * u[:, :2], half_length * z.ravel()])]
    nrm = [u]
    for side in (-1.0, 1.0):  # end caps: concentric rings
        for rho in np.arange(0.0, radius, spacing):
            m = max(1, math.ceil(2.0 * math.pi * rho / spacing))
            a = np.linspace(0, 2 * math.pi, m, endpoint=False)
            z_cap = np.full(m, side * half_length)
            pts.append(np.column_stack([rho * np.cos(a), rho * np.sin(a), z_cap]))
            nrm.append(np.tile([0.0, 0.0, side], (m, 1)))
    return np.vstack(pts), np.vstack(nrm)


def _box_points(half: FloatArray, spacing: float) -> tuple[FloatArray, FloatArray]:
    pts, nrm = [], []
    for axis in range(3):
        a, b = [i for i in range(3) if i != axis]
        ga = np.linspace(-half[a], half[a], max(2, math.ceil(2 * half[a] / spacing) + 1))
        gb = np.linspace(-half[b], half[b], max(2, math.ceil(2 * half[b] / spacing) + 1))
        A, B = np.meshgrid(ga, gb)
        for side in (-1.0, 1.0):
            p = np.zeros((A.size, 3))
            p[:, a], p[:, b], p[:, axis] = A.ravel(), B.ravel(), side * half[axis]
            n = np.zeros_like(p)
            n[:, axis] = side
            pts.append(p)
            nrm.append(n)
    return np.vstack(pts), np.vstack(nrm)


def collision_library() -> Any:
    """The collision library Pinocchio's geometry objects come from: ``coal``, named
    ``hppfcl`` before Pinocchio 3.4 (imported here, only when collision shapes are read)."""
    try:
        import coal
    except ImportError:  # pragma: no cover - Pinocchio < 3.4
        import hppfcl as coal
    return coal


def _inside(shape: object, local: FloatArray, margin: float) -> NDArray[np.bool_]:
    """Mask of points (k, 3), given in the shape's frame, strictly inside it by ``margin``."""
    fcl = collision_library()
    if isinstance(shape, fcl.Sphere):
        return np.linalg.norm(local, axis=1) < float(shape.radius) - margin
    if isinstance(shape, fcl.Cylinder):
        radial = np.linalg.norm(local[:, :2], axis=1)
        return (radial < float(shape.radius) - margin) & (
            np.abs(local[:, 2]) < float(shape.halfLength) - margin
        )
    if isinstance(shape, fcl.Capsule):
        half_length = float(shape.halfLength)
        z = np.clip(local[:, 2], -half_length, half_length)
        d = np.linalg.norm(local - np.column_stack([0 * z, 0 * z, z]), axis=1)
        return d < float(shape.radius) - margin
    if isinstance(shape, fcl.Box):
        return np.all(np.abs(local) < np.asarray(shape.halfSide, dtype=float) - margin, axis=1)
    return np.zeros(len(local), dtype=bool)


def _shape_points(shape: object, spacing: float) -> tuple[FloatArray, FloatArray]:
    fcl = collision_library()
    if isinstance(shape, fcl.Sphere):
        return _sphere_points(float(shape.radius), spacing)
    if isinstance(shape, fcl.Cylinder):
        return _cylinder_points(float(shape.radius), float(shape.halfLength), spacing)
    if isinstance(shape, fcl.Capsule):
        radius, half_length = float(shape.radius), float(shape.halfLength)
        p, n = _cylinder_points(radius, half_length, spacing)
        lateral = n[:, 2] == 0.0
        sp, sn = _sphere_points(radius, spacing)
        caps = [(sp + np.array([0.0, 0.0, s * half_length]), sn) for s in (-1, 1)]
        return (
            np.vstack([p[lateral]] + [c[0] for c in caps]),
            np.vstack([n[lateral]] + [c[1] for c in caps]),
        )
    if isinstance(shape, fcl.Box):
        return _box_points(np.asarray(shape.halfSide, dtype=float), spacing)
    if isinstance(shape, fcl.BVHModelBase) or hasattr(shape, "tri_indices"):
        return _mesh_points(*hull_arrays(shape), spacing)
    kind = type(shape).__name__
    raise ValueError(
        f"collision shape {kind} is not supported (sphere, cylinder, capsule, box, mesh)"
    )


def mesh_arrays(shape: Any) -> tuple[FloatArray, NDArray[np.int64]]:
    """Vertices ``(v, 3)`` [m] (scale applied by the loader) and triangles ``(t, 3)`` of a
    coal mesh."""
    vertices = np.asarray(shape.vertices(), dtype=float)
    tris = np.array(
        [[t[0], t[1], t[2]] for t in (shape.tri_indices(i) for i in range(shape.num_tris))],
        dtype=np.int64,
    ).reshape(-1, 3)
    return vertices, tris


def hull_arrays(shape: Any) -> tuple[FloatArray, NDArray[np.int64]]:
    """Vertices ``(v, 3)`` [m] and outward-wound triangles ``(t, 3)`` of a coal mesh's convex
    hull (qhull, through coal). Contact candidates sit on the hull: it is what MuJoCo collides
    with, a shell around the link, and its winding is outward by construction — a mesh's own
    winding need not be."""
    if shape.convex is None:
        shape.buildConvexHull(True, "Qt")
    cv = shape.convex
    vertices = np.asarray(cv.points(), dtype=float)
    tris = np.array(
        [[cv.polygons(i)[j] for j in range(3)] for i in range(cv.num_polygons)], dtype=np.int64
    ).reshape(-1, 3)
    return vertices, tris


def _mesh_points(
    vertices: FloatArray, tris: NDArray[np.int64], spacing: float
) -> tuple[FloatArray, FloatArray]:
    """About one point per ``spacing²`` of area on each triangle (its centroid and, on
    large triangles, a barycentric lattice), with the triangle's outward normal (triangles
    wound counter-clockwise seen from outside, as :func:`hull_arrays` gives them); and
    points every ``spacing`` along each edge, vertices included, once per face that meets
    there with that face's normal (the normal cone of an edge or vertex, sampled)."""
    a, b, c = vertices[tris[:, 0]], vertices[tris[:, 1]], vertices[tris[:, 2]]
    cross = np.cross(b - a, c - a)
    area2 = np.linalg.norm(cross, axis=1)
    ok = area2 > 1e-14
    a, b, c, cross, area2 = a[ok], b[ok], c[ok], cross[ok], area2[ok]
    normal = cross / area2[:, None]
    pts, nrm = [(a + b + c) / 3.0], [normal]
    # large triangles: m subdivisions per side, points at the centres of the sub-triangles
    m = np.ceil(np.sqrt(0.5 * area2) / spacing).astype(int)
    for k in np.flatnonzero(m > 1):
        mk = int(m[k])
        i, j = np.meshgrid(np.arange(mk), np.arange(mk))
        keep = (i + j) < mk
        u = (i[keep] + 1.0 / 3.0) / mk
        v = (j[keep] + 1.0 / 3.0) / mk
        p = a[k] + np.outer(u, b[k] - a[k]) + np.outer(v, c[k] - a[k])
        pts.append(p)
        nrm.append(np.tile(normal[k], (len(p), 1)))
    # edges and vertices: a contact there pushes along any normal of the cone of the faces
    # that meet there; each face that meets an edge point or a vertex lends its normal
    for e0, e1 in ((a, b), (b, c), (c, a)):
        length = np.linalg.norm(e1 - e0, axis=1)
        steps = np.maximum(1, np.ceil(length / spacing).astype(int))
        for e in range(len(e0)):
            u = np.arange(steps[e] + 1)[:, None] / steps[e]  # the vertex e0 included
            pts.append(e0[e] + u * (e1[e] - e0[e]))
            nrm.append(np.tile(normal[e], (len(u), 1)))
    return np.vstack(pts), np.vstack(nrm)


def surface_candidates(
    model: PinocchioModel, urdf: str | Path | None, joint: int, spacing: float = 0.01
) -> SurfaceCandidates:
    """Points every ``spacing`` [m] on the collision shapes moved by ``joint`` (1-based).

    The URDF's ``<collision>`` shapes — spheres, cylinders, capsules, boxes and meshes
    (STL, DAE, OBJ, read by Pinocchio from the package folders) — come from
    :meth:`PinocchioModel.collision_geometry` (``urdf`` None: the model's own URDF); points
    inside another primitive of the same link are dropped (e.g. a cylinder's end caps inside
    the spheres that make it a capsule).
    """
    check_scalar("spacing", spacing, "m")
    if not 1 <= joint <= model.n:
        raise ValueError(f"joint must be in 1..{model.n}, got {joint!r}")
    if urdf is None or Path(urdf).resolve() == model.urdf.resolve():
        geom = model.collision_geometry()
    else:
        geom = pin.buildGeomFromUrdf(
            model.model,
            str(urdf),
            pin.GeometryType.COLLISION,
            package_dirs=[str(d) for d in package_dirs(urdf)],
        )
    shapes = [(o.geometry, o.placement) for o in geom.geometryObjects if o.parentJoint == joint]
    if not shapes:
        name = Path(urdf).name if urdf is not None else model.urdf.name
        raise ValueError(f"joint {joint} moves no collision geometry in {name}")
    pts, nrm = [], []
    for i, (shape, placement) in enumerate(shapes):
        p, n = _shape_points(shape, spacing)
        R, c = placement.rotation, placement.translation
        p_j, n_j = p @ R.T + c, n @ R.T
        keep = np.ones(len(p_j), dtype=bool)
        for k, (other, pl) in enumerate(shapes):
            if k != i:
                local = (p_j - pl.translation) @ pl.rotation
                keep &= ~_inside(other, local, 1e-6)
        pts.append(p_j[keep])
        nrm.append(-n_j[keep])  # inward: a contact pushes the surface in
    return SurfaceCandidates(joint, np.vstack(pts), np.vstack(nrm))


def candidate_jacobians(
    model: PinocchioModel, q: FloatArray, candidates: SurfaceCandidates
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """World points ``(k, 3)`` [m], inward normals ``(k, 3)`` and linear Jacobians
    ``(k, 3, n)`` [m/rad] of the candidates at configuration ``q`` (n,) [rad]."""
    pin.forwardKinematics(model.model, model.data, q)
    J = pin.computeJointJacobian(model.model, model.data, q, candidates.joint)  # LOCAL
    oMi = model.data.oMi[candidates.joint]
    R = oMi.rotation
    Jv, Jw = R @ J[:3], R @ J[3:]  # world-aligned, at the joint origin
    r = candidates.points @ R.T  # joint origin → point, world axes
    # v_p = v_o + ω × r  →  J_p = J_v − [r]_× J_ω, for every candidate at once
    Jp = Jv[None] - np.cross(r[:, None, :], Jw.T[None, :, :]).transpose(0, 2, 1)
    return r + oMi.translation, candidates.normals @ R.T, Jp
