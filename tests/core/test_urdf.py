"""Mesh paths of stock URDFs resolved as ROS users expect, and continuous joints."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sensorless.core.pinocchio_model import PinocchioModel
from sensorless.core.urdf import MeshNotFound, resolve_mesh, urdf_xml

URDF = """<robot name="one">
  <link name="base"/>
  <link name="arm">
    <inertial><mass value="1.0"/><origin xyz="0.1 0 0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><geometry><mesh filename="{mesh}"/></geometry></collision>
  </link>
  <joint name="j" type="continuous"><parent link="base"/><child link="arm"/>
    <axis xyz="0 0 1"/></joint>
</robot>
"""


def _package(root: Path) -> Path:
    (root / "mypkg" / "meshes").mkdir(parents=True)
    (root / "mypkg" / "meshes" / "arm.stl").write_text("solid arm\\nendsolid arm\\n")
    (root / "mypkg" / "urdf").mkdir()
    return root / "mypkg" / "meshes" / "arm.stl"


def test_package_mesh_beside_the_urdf(tmp_path: Path) -> None:
    mesh = _package(tmp_path)
    urdf = tmp_path / "mypkg" / "urdf" / "one.urdf"
    urdf.write_text(URDF.format(mesh="package://mypkg/meshes/arm.stl"))
    assert resolve_mesh("package://mypkg/meshes/arm.stl", urdf) == mesh
    assert resolve_mesh("../meshes/arm.stl", urdf) == mesh.resolve()  # relative to the URDF
    assert resolve_mesh(f"file://{mesh}", urdf) == mesh


def test_package_mesh_on_ros_package_path(tmp_path: Path, monkeypatch) -> None:
    mesh = _package(tmp_path / "ws" / "src")
    urdf = tmp_path / "elsewhere" / "one.urdf"
    urdf.parent.mkdir()
    urdf.write_text(URDF.format(mesh="package://mypkg/meshes/arm.stl"))
    with pytest.raises(MeshNotFound, match="set ROS_PACKAGE_PATH"):
        resolve_mesh("package://mypkg/meshes/arm.stl", urdf)
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path / "ws" / "src" / "mypkg"))
    assert resolve_mesh("package://mypkg/meshes/arm.stl", urdf) == mesh


def test_continuous_joint_is_one_unlimited_angle(tmp_path: Path) -> None:
    urdf = tmp_path / "one.urdf"
    urdf.write_text(
        URDF.format(mesh="arm.stl").replace("<collision>", "<!--").replace("</collision>", "-->")
    )
    assert 'type="revolute"' in urdf_xml(urdf) and "continuous" not in urdf_xml(urdf)
    model = PinocchioModel(urdf, gravity=(0.0, 0.0, 0.0))
    assert model.n == 1 and model.model.nq == 1  # one q, not (cos, sin)
    lo, hi = model.position_limits
    assert lo[0] == -np.inf and hi[0] == np.inf
    # I_zz about the joint axis: 0.01 + m d² = 0.01 + 1 · 0.1² (parallel axis theorem)
    assert model.M(np.array([2.0]))[0, 0] == pytest.approx(0.02, rel=1e-12)
