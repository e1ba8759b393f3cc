"""Robot configuration (TOML) → a :class:`~sensorless.core.pinocchio_model.PinocchioModel`.

Tables (see ``examples/ur10e/robot.toml``)::

    name = "ur10e"
    [robot]     urdf (relative to this file), gravity (3,) [m/s²], drive_gains (n,) [N·m/A]
                (signed: a negative gain where the drive's current has the opposite sign),
                armature (n,) [kg·m²], locked_joints {name = value}
    [friction]  viscous (n,) [N·m·s/rad], coulomb (n,) [N·m], offset (n,) [N·m],
                smooth_velocity [rad/s], optional load (n,) [-] and scale (n,) [-]:
                τ_f = s (F_v q̇ + (F_c + F_l |g(q)|) tanh(q̇ / v_s) + τ_0)
    [[links]]   joint = "<name>", standard = [I_xx, I_xy, I_xz, I_yy, I_yz, I_zz,
                m c_x, m c_y, m c_z, m] in the joint frame, inertia about its origin —
                overrides the URDF inertia of the body that joint moves
    [[payloads]] link = "<URDF link>", mass [kg], com (3,) [m] in the link frame, optional
                inertia [I_xx, I_xy, I_xz, I_yy, I_yz, I_zz] [kg·m²] about the com: a tool
                or a held part, added to the body of the joint that moves the link
    [observer]  K (n,) [1/s]; optional: without it K_i = 1 / (10 T_s), T_s the median step of
                the log (the residual's time constant spans 10 samples: noise averaged over
                ten, a contact seen within ten — the UR10e's K = 10/s at 100 Hz)
    [log]       the CSV layout, see :mod:`sensorless.offline.logfile`

Every error is a :class:`~sensorless.config.ConfigError` naming the key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from sensorless.config import ConfigError, build_table, read_toml
from sensorless.core.model import FloatArray
from sensorless.core.pinocchio_model import JointFriction, PinocchioModel, inertia_problem
from sensorless.offline.logfile import LogFormat


@dataclass(frozen=True)
class RobotTable:
    """``[robot]``: URDF path, gravity [m/s²], drive gains [N·m/A], armature [kg·m²]."""

    urdf: str
    drive_gains: tuple[float, ...] = ()
    armature: tuple[float, ...] = ()
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    locked_joints: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class FrictionTable:
    """``[friction]``: per joint viscous [N·m·s/rad], Coulomb [N·m], offset [N·m]; width of
    the smooth sign [rad/s]."""

    viscous: tuple[float, ...]
    coulomb: tuple[float, ...]
    offset: tuple[float, ...]
    smooth_velocity: float = 0.01
    load: tuple[float, ...] = ()
    scale: tuple[float, ...] = ()


@dataclass(frozen=True)
class LinkTable:
    """``[[links]]``: standard parameters of the body moved by ``joint``."""

    joint: str
    standard: tuple[float, float, float, float, float, float, float, float, float, float]


@dataclass(frozen=True)
class PayloadTable:
    """``[[payloads]]``: a rigid payload on ``link`` (see the module docstring)."""

    link: str
    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float, float, float, float] | None = None


@dataclass(frozen=True)
class ObserverTable:
    """``[observer]``: diagonal gains ``K`` (n,) [1/s]; empty: by the rule of :func:`gain_rule`."""

    K: tuple[float, ...] = ()


SAMPLES_PER_TIME_CONSTANT = 10


def gain_rule(period: float, n: int) -> FloatArray:
    """Observer gains ``(n,)`` [1/s] for a sample period [s] when none are given: the residual's
    time constant ``1/K`` spans :data:`SAMPLES_PER_TIME_CONSTANT` samples."""
    return np.full(n, 1.0 / (SAMPLES_PER_TIME_CONSTANT * period))


def inertia_from_standard(standard: np.ndarray | tuple[float, ...]) -> pin.Inertia:
    """Pinocchio inertia from ``[I_xx, I_xy, I_xz, I_yy, I_yz, I_zz, m c_x, m c_y, m c_z, m]``
    (joint frame, inertia about the frame origin). Pinocchio's dynamic-parameter vector is
    ``[m, m c, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]`` about the same origin: only the order
    differs, and Pinocchio moves the inertia to the centre of mass itself."""
    Ixx, Ixy, Ixz, Iyy, Iyz, Izz, mx, my, mz, m = (float(v) for v in standard)
    if not m > 0:
        raise ValueError(f"link mass must be > 0 kg, got {m!r}")
    inertia = pin.Inertia.FromDynamicParameters(
        np.array([m, mx, my, mz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz])
    )
    problem = inertia_problem(inertia)
    if problem:
        raise ValueError(problem)
    return inertia


@dataclass(frozen=True)
class RobotConfig:
    """A validated robot file; :meth:`build_model` makes the dynamics model."""

    name: str
    path: Path
    robot: RobotTable
    friction: FrictionTable | None
    links: tuple[LinkTable, ...]
    observer: ObserverTable
    log: LogFormat
    payloads: tuple[PayloadTable, ...] = ()

    @property
    def urdf(self) -> Path:
        """The URDF, resolved against the robot file's folder."""
        return (self.path.parent / self.robot.urdf).resolve()

    def build_model(self, friction: bool = True, identified: bool = True) -> PinocchioModel:
        """The model; ``friction=False`` leaves out the friction model, ``identified=False``
        the identified parts (``[[links]]`` inertias and the armature), to measure what each
        is worth."""
        if not self.urdf.is_file():
            raise ConfigError(f"robot.urdf: no file {self.urdf}")
        rob = self.robot
        fr = self.friction if friction else None
        try:
            model = PinocchioModel(
                self.urdf,
                rob.locked_joints,
                armature=(rob.armature or None) if identified else None,
                friction=JointFriction(
                    fr.viscous, fr.coulomb, fr.offset, fr.smooth_velocity, fr.load, fr.scale
                )
                if fr
                else None,
                gravity=rob.gravity,
            )
        except (ValueError, RuntimeError) as exc:  # RuntimeError: Pinocchio's URDF parser
            message = str(exc).replace("JointFriction.", "friction.")
            raise ConfigError(f"[robot]/[friction]: {message}") from exc
        n = model.n
        for key, values in (
            ("robot.drive_gains", rob.drive_gains),
            ("observer.K", self.observer.K),
            ("log.q", self.log.q),
        ):
            if values and len(values) != n:
                raise ConfigError(
                    f"{key} must have {n} entries (joints of the URDF), got {len(values)}"
                )
        if any(not k > 0 for k in self.observer.K):
            raise ConfigError(f"observer.K must be > 0 in every entry, got {list(self.observer.K)}")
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
        for i, pl in enumerate(self.payloads):  # the payload is part of the setup: always
            try:
                model = model.with_payload(pl.link, pl.mass, pl.com, pl.inertia)
            except ValueError as exc:
                raise ConfigError(f"payloads[{i}]: {exc}") from exc
        return model

    def gains(self, t: FloatArray, n: int) -> FloatArray:
        """Observer gains ``(n,)`` [1/s]: ``observer.K`` if given, else :func:`gain_rule` of
        the median step of sample times ``t`` (N,) [s]."""
        if self.observer.K:
            return np.asarray(self.observer.K, dtype=float)
        return gain_rule(float(np.median(np.diff(t))), n)

    def torque_from(self, current: FloatArray) -> FloatArray:
        """Joint torque ``(N, n)`` [N·m] = drive gain × motor current ``(N, n)`` [A]."""
        if not self.robot.drive_gains:
            raise ConfigError("robot.drive_gains are needed to turn log currents into torques")
        return current * np.asarray(self.robot.drive_gains, dtype=float)


def _array_of_tables(data: dict[str, Any], key: str) -> list[Any]:
    tables = data.get(key, [])
    if not isinstance(tables, list):
        raise ConfigError(f"{key} must be an array of tables [[{key}]]")
    return tables


def load_robot(path: str | Path) -> RobotConfig:
    """Read and validate a robot TOML file."""
    try:
        path = Path(path).resolve()
    except (OSError, RuntimeError) as exc:  # a symbolic-link loop
        raise ConfigError(f"{path}: cannot be resolved: {exc}") from None
    data: dict[str, Any] = read_toml(path)
    allowed = {"name", "robot", "friction", "links", "payloads", "observer", "log"}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ConfigError(f"unknown key {unknown[0]} (allowed: {', '.join(sorted(allowed))})")
    for key in ("robot", "log"):
        if key not in data:
            raise ConfigError(f"missing table [{key}]")
    links = data.get("links", [])
    if not isinstance(links, list):
        raise ConfigError("links must be an array of tables [[links]]")
    gains = build_table(RobotTable, data["robot"], "robot")
    if any(not (g != 0 and math.isfinite(g)) for g in gains.drive_gains):
        raise ConfigError(
            f"robot.drive_gains must be nonzero N·m/A (negative where the current's sign is the"
            f" joint's opposite), got {list(gains.drive_gains)}"
        )
    return RobotConfig(
        name=str(data.get("name", path.stem)),
        path=path,
        robot=gains,
        friction=build_table(FrictionTable, data["friction"], "friction")
        if "friction" in data
        else None,
        links=tuple(build_table(LinkTable, t, f"links[{i}]") for i, t in enumerate(links)),
        observer=build_table(ObserverTable, data.get("observer", {}), "observer"),
        payloads=tuple(
            build_table(PayloadTable, t, f"payloads[{i}]")
            for i, t in enumerate(_array_of_tables(data, "payloads"))
        ),
        log=build_table(LogFormat, data["log"], "log"),
    )
