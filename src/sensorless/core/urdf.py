"""Where a stock URDF's meshes are: ``package://`` and relative paths, as ROS users expect.

A ``package://PKG/rest`` file name is looked up as ``D/PKG/rest`` for each package folder
``D``, in this order: the folders above the URDF (a URDF inside ``PKG/urdf/`` finds ``PKG``
beside itself), every entry of ``ROS_PACKAGE_PATH`` (and its parent, for an entry that is a
package itself), and example-robot-data's ``share`` folder when it is installed. A relative
file name is relative to the URDF's folder; ``file://`` is an absolute path. Pinocchio takes
the same list (``package_dirs``), so Pinocchio and MuJoCo read the same files.
"""

from __future__ import annotations

import functools
import os
from pathlib import Path
from typing import Any

from sensorless.config import InputError


class MeshNotFound(InputError):
    """A mesh named by a URDF is in none of the package folders searched (an input error:
    the message names the URDF and the mesh, not the file being written)."""


def package_dirs(urdf: str | Path) -> list[Path]:
    """Package folders searched for ``package://`` names of ``urdf`` (module docstring)."""
    path = Path(urdf).resolve()
    dirs: list[Path] = list(path.parents)
    for entry in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep):
        if entry:
            p = Path(entry).expanduser()
            dirs += [p, p.parent]
    share = _example_robot_data_share()
    if share is not None:
        dirs.append(share)
    out: list[Path] = []
    for d in dirs:
        if d not in out and d.is_dir():
            out.append(d)
    return out


@functools.lru_cache(maxsize=1)
def _example_robot_data_share() -> Path | None:
    """example-robot-data's ``share`` folder (None if not installed), looked up once: a
    distribution's file list takes some 30 ms to read."""
    from importlib.metadata import PackageNotFoundError, distribution

    try:
        dist = distribution("example-robot-data")
    except PackageNotFoundError:
        return None
    for f in dist.files or ():
        s = str(f)
        if s.endswith("package.xml") and "/example-robot-data/" in s:
            return Path(str(dist.locate_file(f))).parent.parent
    return None


def resolve_mesh(filename: str, urdf: str | Path, dirs: list[Path] | None = None) -> Path:
    """The file a URDF ``<mesh filename=…>`` names (module docstring); :class:`MeshNotFound`
    naming it and the folders searched if it is in none."""
    base = Path(urdf).resolve().parent
    if filename.startswith("file://"):
        p = Path(filename[len("file://") :])
        if p.is_file():
            return p
        raise MeshNotFound(f"mesh {filename!r} of {Path(urdf).name} does not exist")
    if filename.startswith("package://"):
        rest = filename[len("package://") :]
        searched = dirs if dirs is not None else package_dirs(urdf)
        for d in searched:
            if (d / rest).is_file():
                return d / rest
        raise MeshNotFound(
            f"mesh {filename!r} of {Path(urdf).name} is in none of the package folders"
            f" ({', '.join(str(d) for d in searched[:6])}{', …' if len(searched) > 6 else ''});"
            " set ROS_PACKAGE_PATH to the folder that holds the package"
        )
    p = (base / filename).resolve()
    if p.is_file():
        return p
    raise MeshNotFound(f"mesh {filename!r} of {Path(urdf).name} does not exist (looked in {base})")


def urdf_xml(urdf: str | Path) -> str:
    """The URDF's text with every ``continuous`` joint made ``revolute`` without position
    limits (``±1e9`` rad; its effort and velocity limits kept): a continuous joint is a
    revolute one whose angle is not wrapped, and the observer's ``q`` is one number per
    joint (Pinocchio would give it ``cos, sin``). Everything else is left as it is."""
    import xml.etree.ElementTree as ET

    path = Path(urdf)
    try:
        root = ET.fromstring(path.read_text(encoding="utf-8"))
    except ET.ParseError as exc:
        raise ValueError(f"{path.name} is not valid XML: {exc}") from exc
    check_tree(root, path.name)
    changed = False
    for joint in root.iter("joint"):
        if joint.get("type") == "continuous":
            joint.set("type", "revolute")
            limit = joint.find("limit")
            if limit is None:
                limit = ET.SubElement(joint, "limit", effort="0", velocity="0")
            limit.set("lower", "-1e9")
            limit.set("upper", "1e9")
            changed = True
    if not changed:
        return path.read_text(encoding="utf-8")
    return ET.tostring(root, encoding="unicode")


def check_tree(root: Any, name: str) -> None:
    """A URDF must describe a tree (a serial arm is one): ``ValueError`` naming the link
    that two joints move — a closed chain, which URDF cannot express and Pinocchio would
    report as a missing body. Only the robot's own joints count (a ``<transmission>`` names
    joints too)."""
    parent_of: dict[str, str] = {}
    for joint in root.findall("joint"):
        child = joint.find("child")
        link = None if child is None else child.get("link")
        if link is None:
            continue  # Pinocchio names what is wrong with it
        if link in parent_of:
            raise ValueError(
                f"{name}: link {link!r} is the child of two joints, {parent_of[link]!r} and"
                f" {joint.get('name')!r}: a closed chain; sensorless takes serial arms (a URDF"
                " tree): remove one of the joints"
            )
        parent_of[link] = str(joint.get("name"))
