"""Obstacles of every plant: circles (planar 2R, own contact model) and spring-mounted
spheres and boxes (MuJoCo). Units: m, N/m, N·s/m, kg.

World frame: the robot's URDF frame. The analytic 2R arm moves in the plane ``(x, y)`` of
the paper, which is the world's ``x–z`` plane (``robots/planar_2r.urdf``), so a circle of
centre ``(c_x, c_y)`` is the sphere of centre ``(c_x, 0, c_y)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from sensorless.core.model import check_scalar


def _check_center(name: str, center: Sequence[float], dim: int) -> None:
    if len(center) != dim or not all(math.isfinite(c) for c in center):
        raise ValueError(f"{name} must be {dim} finite numbers [m], got {center!r}")


def _check_mount(kind: str, stiffness: float, damping: float, mass: float) -> None:
    if not (stiffness > 0):  # inf allowed: a fixed obstacle
        raise ValueError(f"{kind} stiffness must be > 0 N/m (inf = fixed), got {stiffness!r}")
    check_scalar(f"{kind} damping", damping, "N·s/m", allow_zero=True)
    check_scalar(f"{kind} mass", mass, "kg")


@dataclass(frozen=True)
class CircleObstacle:
    """Compliant disc in the plane of a planar arm: ``center`` (2,) [m], ``radius`` ``ρ``
    [m] > 0, ``stiffness`` ``K_c`` [N/m] > 0, ``damping`` ``D_c`` [N·s/m] >= 0. The RK4
    plant's contact is a massless spring; MuJoCo builds it as a spring-mounted sphere of
    ``mass`` [kg] (a massless spring cannot be built from MuJoCo's contact constraint)."""

    center: tuple[float, float]
    radius: float
    stiffness: float
    damping: float = 0.0
    mass: float = 0.01

    def __post_init__(self) -> None:
        _check_center("circle center", self.center, 2)
        check_scalar("circle radius", self.radius, "m")
        check_scalar("circle stiffness", self.stiffness, "N/m")
        check_scalar("circle damping", self.damping, "N·s/m", allow_zero=True)
        check_scalar("circle mass", self.mass, "kg")

    def as_sphere(self, link_radius: float) -> SphereObstacle:
        """The MuJoCo sphere in the world ``x–z`` plane, its radius reduced by the links'
        collision radius so that contact starts where the circle touches the link's axis."""
        return SphereObstacle(
            (self.center[0], 0.0, self.center[1]),
            self.radius - link_radius,
            self.stiffness,
            self.damping,
            self.mass,
        )


@dataclass(frozen=True)
class SphereObstacle:
    """Sphere at rest at ``center`` (3,) [m], ``radius`` [m], mounted on an isotropic spring
    of ``stiffness`` [N/m] (``inf``: fixed) with ``damping`` [N·s/m] and ``mass`` [kg]."""

    center: tuple[float, float, float]
    radius: float
    stiffness: float
    damping: float = 0.0
    mass: float = 0.1

    def __post_init__(self) -> None:
        _check_center("sphere center", self.center, 3)
        check_scalar("sphere radius", self.radius, "m")
        _check_mount("sphere", self.stiffness, self.damping, self.mass)


@dataclass(frozen=True)
class BoxObstacle:
    """Axis-aligned box at rest at ``center`` (3,) [m] with ``half_size`` (3,) [m], mounted
    like :class:`SphereObstacle` (``stiffness`` [N/m], ``damping`` [N·s/m], ``mass`` [kg])."""

    center: tuple[float, float, float]
    half_size: tuple[float, float, float]
    stiffness: float
    damping: float = 0.0
    mass: float = 0.1

    def __post_init__(self) -> None:
        _check_center("box center", self.center, 3)
        if len(self.half_size) != 3 or any(not (h > 0) for h in self.half_size):
            raise ValueError(f"box half_size must be 3 numbers > 0 m, got {self.half_size!r}")
        _check_mount("box", self.stiffness, self.damping, self.mass)


Obstacle = CircleObstacle | SphereObstacle | BoxObstacle
MountedObstacle = SphereObstacle | BoxObstacle
