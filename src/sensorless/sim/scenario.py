"""Scenario files (TOML) validated into frozen dataclasses.

Every table maps to one dataclass; an unknown key, a missing key, a wrong type or a bad
value raises :class:`ConfigError` naming the key as ``table.key``. See
``scenarios/paper_2r.toml`` for a documented example.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sensorless.config import ConfigError, build_table, read_toml
from sensorless.core.control import HybridGains
from sensorless.core.planar2r import Planar2RParams
from sensorless.core.supervisor import SupervisorConfig
from sensorless.sim.contact import CircleObstacle


def _positive(path: str, value: float) -> None:
    if not value > 0:
        raise ConfigError(f"{path} must be > 0, got {value!r}")


def _positive_all(path: str, values: tuple[float, ...], n: int = 2) -> None:
    if len(values) != n:
        raise ConfigError(f"{path} must have {n} entries, got {len(values)}")
    if any(not v > 0 for v in values):
        raise ConfigError(f"{path} must be > 0 in every entry, got {list(values)}")


PLANTS = ("own", "mujoco")


@dataclass(frozen=True)
class SimulationConfig:
    """Time base and initial state. ``duration``, ``control_period`` [s]; ``plant_step`` [s]
    must divide ``control_period`` exactly; ``q0`` [rad], ``qd0`` [rad/s]; ``plant``:
    ``"own"`` (RK4 of the analytic model) or ``"mujoco"`` (:mod:`sensorless.sim.mujoco_2r`,
    Euler at ``plant_step``, obstacles of mass ``obstacle_mass`` [kg])."""

    duration: float
    control_period: float
    plant_step: float
    q0: tuple[float, float]
    qd0: tuple[float, float] = (0.0, 0.0)
    plant: str = "own"
    obstacle_mass: float = 0.01

    def __post_init__(self) -> None:
        if self.plant not in PLANTS:
            raise ConfigError(f"simulation.plant must be one of {PLANTS}, got {self.plant!r}")
        _positive("simulation.obstacle_mass", self.obstacle_mass)
        _positive("simulation.duration", self.duration)
        _positive("simulation.control_period", self.control_period)
        _positive("simulation.plant_step", self.plant_step)
        if self.plant_step > self.control_period:
            raise ConfigError(
                f"simulation.plant_step ({self.plant_step}) must not exceed"
                f" simulation.control_period ({self.control_period})"
            )
        ratio = self.control_period / self.plant_step
        if abs(ratio - round(ratio)) > 1e-9 * ratio:
            raise ConfigError(
                f"simulation.control_period ({self.control_period}) must be an integer multiple"
                f" of simulation.plant_step ({self.plant_step}), ratio is {ratio}"
            )
        if self.duration < self.control_period:
            raise ConfigError("simulation.duration must be at least one control_period")
        for name in ("q0", "qd0"):
            if len(getattr(self, name)) != 2:
                raise ConfigError(f"simulation.{name} must have 2 entries")

    @property
    def substeps(self) -> int:
        """Plant steps per control period."""
        return round(self.control_period / self.plant_step)


@dataclass(frozen=True)
class SensorConfig:
    """``counts_per_turn`` per joint (8192 ↔ π/4096 rad); ``random_offsets`` draws the encoder
    grid offset within one count from ``seed``; ``velocity_filter`` is ``τ_f`` [s] (0 = none)."""

    counts_per_turn: tuple[float, float]
    velocity_filter: float
    random_offsets: bool = True
    seed: int = 0

    def __post_init__(self) -> None:
        _positive_all("sensors.counts_per_turn", self.counts_per_turn)
        if not self.velocity_filter >= 0:
            raise ConfigError(
                f"sensors.velocity_filter must be >= 0 s, got {self.velocity_filter!r}"
            )
        if self.seed < 0:
            raise ConfigError(f"sensors.seed must be >= 0, got {self.seed!r}")

    @property
    def resolution(self) -> tuple[float, ...]:
        """Encoder count size per joint [rad]."""
        return tuple(2.0 * math.pi / c for c in self.counts_per_turn)


OBSERVER_VELOCITY = ("raw", "filtered")


@dataclass(frozen=True)
class ObserverConfig:
    """Diagonal gains ``K`` of eq. (5) [1/s]; which velocity the observer reads (``"raw"``
    difference or ``"filtered"``); ``residual_filter``: time constant [s] of a first-order
    low-pass on the residual before detection and control (0 = none)."""

    K: tuple[float, float]
    velocity: str = "filtered"
    residual_filter: float = 0.0

    def __post_init__(self) -> None:
        _positive_all("observer.K", self.K)
        if self.velocity not in OBSERVER_VELOCITY:
            raise ConfigError(
                f"observer.velocity must be one of {OBSERVER_VELOCITY}, got {self.velocity!r}"
            )
        if not self.residual_filter >= 0:
            raise ConfigError(
                f"observer.residual_filter must be >= 0 s, got {self.residual_filter!r}"
            )


@dataclass(frozen=True)
class DetectionConfig:
    """Per-joint thresholds [N·m] and arming delay [s]."""

    thresholds: tuple[float, float]
    arming_delay: float = 0.0

    def __post_init__(self) -> None:
        _positive_all("detection.thresholds", self.thresholds)
        if not self.arming_delay >= 0:
            raise ConfigError(f"detection.arming_delay must be >= 0 s, got {self.arming_delay!r}")


@dataclass(frozen=True)
class FreeMotionConfig:
    """Computed-torque regulation: set point ``q_d`` [rad], gains ``Kp`` [1/s²], ``Kd`` [1/s]."""

    q_d: tuple[float, float]
    Kp: tuple[float, float]
    Kd: tuple[float, float]

    def __post_init__(self) -> None:
        if len(self.q_d) != 2:
            raise ConfigError("free_motion.q_d must have 2 entries")
        _positive_all("free_motion.Kp", self.Kp)
        _positive_all("free_motion.Kd", self.Kd)


@dataclass(frozen=True)
class HybridConfig:
    """Hybrid task (eq. 17): ``f_d`` [N·m]; ``s_d(t) = s_amplitude sin(2π s_frequency (t − t_sw))``
    [rad/s], timed from the switch; gains and the direction floor ``r_min`` [N·m]."""

    f_d: float
    s_amplitude: float
    s_frequency: float
    K_Ps: float
    K_Is: float
    K_Pf: float
    K_If: float
    r_min: float

    def __post_init__(self) -> None:
        _positive("hybrid.f_d", self.f_d)
        if not self.s_amplitude >= 0:
            raise ConfigError(f"hybrid.s_amplitude must be >= 0 rad/s, got {self.s_amplitude!r}")
        if not self.s_frequency >= 0:
            raise ConfigError(f"hybrid.s_frequency must be >= 0 Hz, got {self.s_frequency!r}")
        for name in ("K_Ps", "K_Is", "K_Pf", "K_If", "r_min"):
            _positive(f"hybrid.{name}", getattr(self, name))

    def gains(self) -> HybridGains:
        """The core controller's gains."""
        return HybridGains(self.K_Ps, self.K_Is, self.K_Pf, self.K_If, self.r_min)


@dataclass(frozen=True)
class ReportConfig:
    """Hybrid-phase statistics start ``settle_after_switch`` [s] after the switch."""

    settle_after_switch: float = 6.0

    def __post_init__(self) -> None:
        if not self.settle_after_switch >= 0:
            raise ConfigError("report.settle_after_switch must be >= 0 s")


@dataclass(frozen=True)
class Scenario:
    """A complete closed-loop 2R experiment."""

    name: str
    simulation: SimulationConfig
    sensors: SensorConfig
    observer: ObserverConfig
    detection: DetectionConfig
    free_motion: FreeMotionConfig
    supervisor: SupervisorConfig
    hybrid: HybridConfig
    obstacles: tuple[CircleObstacle, ...]
    robot: Planar2RParams = field(default_factory=Planar2RParams)
    report: ReportConfig = field(default_factory=ReportConfig)


# ---------------------------------------------------------------------------- loading
_SECTIONS: dict[str, type] = {
    "simulation": SimulationConfig,
    "sensors": SensorConfig,
    "observer": ObserverConfig,
    "detection": DetectionConfig,
    "free_motion": FreeMotionConfig,
    "supervisor": SupervisorConfig,
    "hybrid": HybridConfig,
    "robot": Planar2RParams,
    "report": ReportConfig,
}
_OPTIONAL = {"robot", "report"}


def build_document(
    data: dict[str, Any],
    tables: dict[str, type],
    optional: set[str],
    obstacle_table: type,
    extra_keys: tuple[str, ...] = (),
) -> dict[str, Any]:
    """Validate a scenario document's ``name``, tables and ``[[obstacles]]`` into keyword
    arguments; unknown keys, missing tables and bad values name the key."""
    allowed = {"name", "obstacles", *extra_keys, *tables}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ConfigError(f"unknown key {unknown[0]} (allowed: {', '.join(sorted(allowed))})")
    name = data.get("name")
    if not isinstance(name, str) or not name:
        raise ConfigError(f"name must be a non-empty string, got {name!r}")
    kwargs: dict[str, Any] = {"name": name}
    for key, cls in tables.items():
        if key in data:
            kwargs[key] = build_table(cls, data[key], key)
        elif key not in optional:
            raise ConfigError(f"missing table [{key}]")
    obstacles = data.get("obstacles")
    if not isinstance(obstacles, list) or not obstacles:
        raise ConfigError("obstacles must be a non-empty array of tables [[obstacles]]")
    kwargs["obstacles"] = tuple(
        build_table(obstacle_table, o, f"obstacles[{i}]").build(f"obstacles[{i}]")
        for i, o in enumerate(obstacles)
    )
    return kwargs


def scenario_from_dict(data: dict[str, Any]) -> Scenario:
    """Validate a parsed TOML document into a :class:`Scenario`."""
    return Scenario(**build_document(data, _SECTIONS, _OPTIONAL, _ObstacleTable))


@dataclass(frozen=True)
class _ObstacleTable:
    type: str
    center: tuple[float, float]
    radius: float
    stiffness: float
    damping: float = 0.0

    def build(self, path: str) -> CircleObstacle:
        if self.type != "circle":
            raise ConfigError(f"{path}.type must be 'circle', got {self.type!r}")
        try:
            return CircleObstacle(self.center, self.radius, self.stiffness, self.damping)
        except ValueError as exc:
            raise ConfigError(f"{path}: {exc}") from exc


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a (planar 2R) scenario TOML file."""
    return scenario_from_dict(read_toml(path))
