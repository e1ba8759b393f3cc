"""One robot description, read by a scenario, a robot file for logs and the live monitor.

The tables (the same in every file that describes a robot)::

    [robot]      model = "planar2r" (+ [robot.planar2r], the paper's arm) or urdf = "<path
                 relative to the file>" | "example-robot-data:<path>"; locked_joints {name =
                 value} [rad or m], gravity (3,) [m/s²], armature (n,) [kg·m²], drive_gains
                 (n,) [N·m/A] (signed: negative where the current's sign is the joint's
                 opposite), effort_limits (the drives saturate at the URDF's limits)
    [friction]   :class:`~sensorless.core.pinocchio_model.JointFriction`: viscous (n,)
                 [N·m·s/rad], coulomb (n,) [N·m], offset (n,) [N·m], smooth_velocity [rad/s],
                 load (n,) [-], scale (n,) [-]
    [[links]]    joint = "<name>", standard = [I_xx, I_xy, I_xz, I_yy, I_yz, I_zz, m c_x,
                 m c_y, m c_z, m] in the joint frame, inertia about its origin: overrides the
                 URDF inertia of the body that joint moves (identified parameters)
    [[payloads]] :class:`Payload`: a tool or a held part on a URDF link

A :class:`RobotSpec` that exists is valid as far as a file tells; :meth:`RobotSpec.build_model`
checks the rest against the URDF. Every error is a :class:`~sensorless.config.ConfigError`
naming the key.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from sensorless.config import ConfigError, build_table
from sensorless.core.model import FloatArray, RobotModel
from sensorless.core.pinocchio_model import (
    JointFriction,
    PinocchioModel,
    inertia_from_standard,
    inertia_problem,
)
from sensorless.core.planar2r import Planar2R, Planar2RParams

ANALYTIC = ("planar2r",)
EXAMPLE_ROBOT_DATA = "example-robot-data:"
TABLES = ("robot", "friction", "links", "payloads")  # the keys of a document a robot takes


@dataclass(frozen=True)
class Payload:
    """A rigid payload on URDF ``link``: ``mass`` [kg] >= 0 (0: none, as a study may draw it),
    centre of mass ``com`` (3,) [m] in
    the link's frame, rotational inertia about it ``inertia`` = ``[I_xx, I_xy, I_xz, I_yy,
    I_yz, I_zz]`` [kg·m²] in the link's axes (absent: a point mass)."""

    link: str
    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float, float, float, float] | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mass) and self.mass >= 0):
            raise ValueError(f"Payload.mass must be >= 0 kg, got {self.mass!r}")
        if self.inertia is not None and self.mass > 0:
            Ixx, Ixy, Ixz, Iyy, Iyz, Izz = self.inertia
            rotational = np.array([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]])
            body = pin.Inertia(self.mass, np.asarray(self.com, dtype=float), rotational)
            problem = inertia_problem(body)
            if problem:
                raise ValueError(f"Payload.inertia: {problem}")


@dataclass(frozen=True)
class LinkInertia:
    """Standard parameters ``standard`` (10,) of the body moved by ``joint`` (module
    docstring)."""

    joint: str
    standard: tuple[float, float, float, float, float, float, float, float, float, float]


NOT_A_KEY = {"not_a_key": True}  # a field of RobotSpec that [robot] does not hold


URDF_ONLY = ("locked_joints", "gravity", "armature", "drive_gains")  # robot keys of a URDF arm


@dataclass(frozen=True)
class RobotSpec:
    """A robot (module docstring): the ``[robot]`` keys, exactly one of ``model`` or
    ``urdf``; ``path``, the resolved URDF (None for an analytic model); the joint ``friction``
    (None: none), identified ``links`` inertias and ``payloads``, from their own tables."""

    model: str = ""
    urdf: str = ""
    planar2r: Planar2RParams = field(default_factory=Planar2RParams)
    locked_joints: dict[str, float] = field(default_factory=dict)
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    armature: tuple[float, ...] = ()
    drive_gains: tuple[float, ...] = ()
    effort_limits: bool = True
    path: Path | None = field(default=None, metadata=NOT_A_KEY)
    friction: JointFriction | None = field(default=None, metadata=NOT_A_KEY)
    links: tuple[LinkInertia, ...] = field(default=(), metadata=NOT_A_KEY)
    payloads: tuple[Payload, ...] = field(default=(), metadata=NOT_A_KEY)

    def __post_init__(self) -> None:
        if bool(self.model) == bool(self.urdf):
            raise ConfigError("robot: give exactly one of model (e.g. 'planar2r') or urdf")
        if self.model and self.model not in ANALYTIC:
            raise ConfigError(f"robot.model must be one of {ANALYTIC}, got {self.model!r}")
        if any(not (g != 0 and math.isfinite(g)) for g in self.drive_gains):
            raise ConfigError(
                "robot.drive_gains must be nonzero N·m/A (negative where the current's sign is"
                f" the joint's opposite), got {list(self.drive_gains)}"
            )
        if any(not a >= 0 for a in self.armature):
            raise ConfigError(f"robot.armature must be >= 0 kg·m², got {list(self.armature)}")
        if self.model:
            given = [k for k in ("friction", "links", "payloads") if getattr(self, k)]
            defaults = {f.name: f.default for f in dataclasses.fields(self)}
            defaults["locked_joints"] = {}
            given += [f"robot.{k}" for k in URDF_ONLY if getattr(self, k) != defaults[k]]
            if given:
                raise ConfigError(_for_urdf_robots(given[0], self.model))
        elif self.planar2r != Planar2RParams():
            raise ConfigError("[robot.planar2r] is for robot.model = 'planar2r', not a URDF")

    @property
    def analytic(self) -> bool:
        """Whether the robot is an analytic model (the paper's 2R), not a URDF."""
        return bool(self.model)

    def build_model(self, friction: bool = True, identified: bool = True) -> RobotModel:
        """The dynamics model; ``friction=False`` leaves out the friction model,
        ``identified=False`` the identified parts (``[[links]]`` inertias and the armature),
        to measure what each is worth. Payloads are part of the set-up: always in."""
        if self.model:
            return Planar2R(self.planar2r)
        if self.path is None:
            raise ConfigError("robot.urdf: not resolved (robot_spec resolves it)")
        if not self.path.is_file():
            raise ConfigError(f"robot.urdf: no file {self.path}")
        try:
            model = PinocchioModel(
                self.path,
                self.locked_joints,
                armature=(self.armature or None) if identified else None,
                friction=self.friction if friction else None,
                gravity=self.gravity,
            )
        except (ValueError, RuntimeError) as exc:  # RuntimeError: Pinocchio's URDF parser
            message = str(exc).replace("JointFriction.", "friction.")
            raise ConfigError(f"[robot]/[friction]: {message}") from exc
        check_joint_count(self, model.n)
        if identified and self.links:
            inertias = {}
            for i, link in enumerate(self.links):
                if link.joint in inertias:
                    raise ConfigError(
                        f"links[{i}].joint: {link.joint!r} is given twice; one [[links]] per joint"
                    )
                try:
                    inertias[link.joint] = inertia_from_standard(link.standard)
                except ValueError as exc:
                    raise ConfigError(f"links[{i}].standard: {exc}") from exc
            try:
                model = model.with_link_inertias(inertias)
            except ValueError as exc:
                raise ConfigError(f"links: {exc}") from exc
        for i, pl in enumerate(self.payloads):
            if pl.mass == 0:
                continue
            try:
                model = model.with_payload(pl.link, pl.mass, pl.com, pl.inertia)
            except ValueError as exc:
                raise ConfigError(f"payloads[{i}]: {exc}") from exc
        return model

    def torque_from(self, current: FloatArray) -> FloatArray:
        """Joint torque ``(N, n)`` [N·m] = drive gain × motor current ``(N, n)`` [A]."""
        if not self.drive_gains:
            raise ConfigError("robot.drive_gains are needed to turn log currents into torques")
        return current * np.asarray(self.drive_gains, dtype=float)


def _for_urdf_robots(key: str, model: str) -> str:
    gravity = " (its gravity: robot.planar2r.g0)" if key == "robot.gravity" else ""
    return f"{key} is for URDF robots; robot.model = {model!r} is the paper's exact arm{gravity}"


def resolve_urdf(spec: str, base: Path) -> Path:
    """``"example-robot-data:<path>"`` or a path relative to ``base`` → an existing file."""
    if spec.startswith(EXAMPLE_ROBOT_DATA):
        from sensorless.robots import example_robot_data_urdf

        try:
            return example_robot_data_urdf(spec[len(EXAMPLE_ROBOT_DATA) :])
        except FileNotFoundError as exc:
            raise ConfigError(f"robot.urdf: {exc}") from exc
    try:
        path = (base / spec).resolve()
    except (OSError, RuntimeError) as exc:  # a symbolic-link loop
        raise ConfigError(f"robot.urdf: {base / spec} cannot be resolved: {exc}") from None
    if not path.is_file():
        raise ConfigError(f"robot.urdf: no file {path}")
    return path


def array_of_tables(data: Mapping[str, Any], key: str) -> list[Any]:
    """``data[key]`` as a list of tables (absent: empty); ``ConfigError`` if it is not one."""
    tables = data.get(key, [])
    if not isinstance(tables, list) or not all(isinstance(t, dict) for t in tables):
        raise ConfigError(f"{key} must be an array of tables [[{key}]]")
    return tables


def robot_spec(data: Mapping[str, Any], base: Path) -> RobotSpec:
    """The robot of a parsed document (its :data:`TABLES`; other keys are the caller's);
    ``base`` is the folder the URDF path resolves against."""
    if "robot" not in data:
        raise ConfigError("missing table [robot]")
    table = data["robot"]
    spec = build_table(RobotSpec, table, "robot")
    given = [k for k in URDF_ONLY if k in table]
    if spec.urdf and "planar2r" in table:
        raise ConfigError("[robot.planar2r] is for robot.model = 'planar2r', not a URDF")
    if spec.model and given:
        raise ConfigError(_for_urdf_robots(f"robot.{given[0]}", spec.model))
    return dataclasses.replace(
        spec,
        path=resolve_urdf(spec.urdf, base) if spec.urdf else None,
        friction=build_table(JointFriction, data["friction"], "friction")
        if "friction" in data
        else None,
        links=tuple(
            build_table(LinkInertia, t, f"links[{i}]")
            for i, t in enumerate(array_of_tables(data, "links"))
        ),
        payloads=tuple(
            build_table(Payload, t, f"payloads[{i}]")
            for i, t in enumerate(array_of_tables(data, "payloads"))
        ),
    )


def check_joint_count(spec: RobotSpec, n: int) -> None:
    """Every per-joint entry of ``spec`` has ``n`` entries, else ``ConfigError`` naming it."""
    per_joint = {"robot.armature": spec.armature, "robot.drive_gains": spec.drive_gains}
    if spec.friction is not None:
        per_joint["friction.viscous"] = spec.friction.viscous
    for key, values in per_joint.items():
        if values and len(values) != n:
            raise ConfigError(f"{key} must have {n} entries (one per joint), got {len(values)}")
