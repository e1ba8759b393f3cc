"""A stock URDF as a MuJoCo model whose collision shapes are Pinocchio's, mesh for mesh.

MuJoCo's URDF reader takes a mesh's file name without its folder, knows neither
``package://`` nor DAE, and stops at the first mesh it cannot read. A URDF whose collision
shapes include meshes is therefore read by MuJoCo with its ``<visual>`` and ``<collision>``
elements removed (bodies, joints and inertias only), and the collision shapes are added from
the ``pin.GeometryModel`` that Pinocchio builds from the same file (:mod:`sensorless.core.urdf`
finds the meshes): primitives as primitives, meshes as MuJoCo meshes of the same vertices and
triangles (MuJoCo collides with their convex hulls). Static links are kept as bodies
(``fusestatic`` off) so that each shape sits on its own link. A URDF with primitive
collision shapes only is read by MuJoCo itself, as before.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from sensorless.core.surfaces import collision_library, mesh_arrays
from sensorless.core.urdf import MeshNotFound, package_dirs, urdf_xml


def has_mesh_collisions(xml: str) -> bool:
    """Whether a URDF text has a ``<collision>`` whose geometry is a mesh."""
    root = ET.fromstring(xml)
    return any(c.find("geometry/mesh") is not None for c in root.iter("collision"))


def _strip(xml: str) -> str:
    root = ET.fromstring(xml)
    for link in root.iter("link"):
        for child in list(link):
            if child.tag in ("visual", "collision"):
                link.remove(child)
    return ET.tostring(root, encoding="unicode")


def _quat(R: np.ndarray) -> list[float]:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).ravel())
    return q.tolist()


def spec_from_urdf(urdf: str | Path) -> mujoco.MjSpec:
    """The MuJoCo spec of ``urdf`` (module docstring). Continuous joints are revolute
    without limits, as for Pinocchio (:func:`sensorless.core.urdf.urdf_xml`)."""
    path = Path(urdf)
    xml = urdf_xml(path)
    if not has_mesh_collisions(xml):
        if xml == path.read_text(encoding="utf-8"):
            return mujoco.MjSpec.from_file(str(path))
        return mujoco.MjSpec.from_string(xml)
    spec = mujoco.MjSpec.from_string(_strip(xml))
    spec.compiler.fusestatic = False
    model = pin.buildModelFromXML(xml)
    try:
        geom = pin.buildGeomFromUrdfString(
            model,
            xml,
            pin.GeometryType.COLLISION,
            package_dirs=[str(d) for d in package_dirs(path)],
        )
    except ValueError as exc:
        raise MeshNotFound(f"{path.name}: {exc}") from exc
    fcl = collision_library()
    bodies = {b.name: b for b in spec.bodies}
    for k, obj in enumerate(geom.geometryObjects):
        frame = model.frames[obj.parentFrame]
        body = bodies.get(frame.name)
        if body is None:  # a shape on the world link: it never moves, never collides
            continue
        placement = frame.placement.inverse() * obj.placement  # in the link's frame
        shape = obj.geometry
        g = body.add_geom()
        g.name = f"collision_{k}_{obj.name}"
        g.pos = np.asarray(placement.translation, dtype=float).tolist()
        g.quat = _quat(placement.rotation)
        if isinstance(shape, fcl.Sphere):
            g.type, g.size = mujoco.mjtGeom.mjGEOM_SPHERE, [float(shape.radius), 0.0, 0.0]
        elif isinstance(shape, fcl.Box):
            g.type, g.size = mujoco.mjtGeom.mjGEOM_BOX, np.asarray(shape.halfSide).tolist()
        elif isinstance(shape, fcl.Cylinder):
            g.type = mujoco.mjtGeom.mjGEOM_CYLINDER
            g.size = [float(shape.radius), float(shape.halfLength), 0.0]
        elif isinstance(shape, fcl.Capsule):
            g.type = mujoco.mjtGeom.mjGEOM_CAPSULE
            g.size = [float(shape.radius), float(shape.halfLength), 0.0]
        else:
            vertices, tris = mesh_arrays(shape)
            mesh = spec.add_mesh()
            mesh.name = g.name + "_mesh"
            mesh.uservert = vertices.ravel().tolist()
            mesh.userface = tris.ravel().tolist()
            g.type, g.meshname = mujoco.mjtGeom.mjGEOM_MESH, mesh.name
        g.mass = 0.0  # inertias are the URDF's <inertial>, as Pinocchio has them
        g.density = 0.0
    return spec
