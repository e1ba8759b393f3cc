"""Scenario files (TOML) for any URDF arm simulated in MuJoCo, validated into dataclasses.

A file has ``kind = "urdf_arm"`` and the tables ``[robot]``, ``[simulation]``,
``[trajectory]``, ``[sensors]``, ``[observer]``, ``[detection]``, ``[free_motion]``,
``[[obstacles]]`` and optionally ``[supervisor]`` + ``[hybrid]`` (switch to the n-joint
hybrid law once quasi-static in contact) and ``[report]``. Per-joint arrays must have one
entry per unlocked joint; the error names the key. See ``scenarios/panda/``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sensorless.config import ALLOW_INF, ConfigError, read_toml
from sensorless.core.control import HybridGains
from sensorless.core.supervisor import SupervisorConfig
from sensorless.sim.mujoco_plant import BoxObstacle, Obstacle, SphereObstacle
from sensorless.sim.scenario import build_document

EXAMPLE_ROBOT_DATA = "example-robot-data:"


def _nonneg(path: str, value: float) -> None:
    if not value >= 0:
        raise ConfigError(f"{path} must be >= 0, got {value!r}")


def _pos(path: str, value: float) -> None:
    if not value > 0:
        raise ConfigError(f"{path} must be > 0, got {value!r}")


@dataclass(frozen=True)
class ArmRobotConfig:
    """``urdf``: path relative to the scenario file, or ``"example-robot-data:<path>"``;
    ``locked_joints``: joint name → value [rad or m]; ``gravity`` (3,) [m/s²]."""

    urdf: str
    locked_joints: dict[str, float] = field(default_factory=dict)
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)


@dataclass(frozen=True)
class ArmSimulationConfig:
    """``duration``, ``control_period`` [s]; MuJoCo ``plant_step`` [s] divides the period;
    ``q0`` (n,) [rad] initial configuration, at rest."""

    duration: float
    control_period: float
    plant_step: float
    q0: tuple[float, ...]

    def __post_init__(self) -> None:
        for name in ("duration", "control_period", "plant_step"):
            _pos(f"simulation.{name}", getattr(self, name))
        ratio = self.control_period / self.plant_step
        if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-9 * ratio:
            raise ConfigError(
                f"simulation.control_period ({self.control_period}) must be an integer multiple"
                f" of simulation.plant_step ({self.plant_step})"
            )

    @property
    def substeps(self) -> int:
        """MuJoCo steps per control period."""
        return round(self.control_period / self.plant_step)


@dataclass(frozen=True)
class TrajectoryConfig:
    """Quintic joint trajectory from ``simulation.q0`` (at ``t_start`` [s]) to ``q_goal`` (n,)
    [rad] in ``move_time`` [s], at rest at both ends."""

    q_goal: tuple[float, ...]
    t_start: float
    move_time: float

    def __post_init__(self) -> None:
        _nonneg("trajectory.t_start", self.t_start)
        _pos("trajectory.move_time", self.move_time)


ARM_VELOCITY = ("differentiated", "exact")


@dataclass(frozen=True)
class ArmSensorConfig:
    """Encoders with ``counts_per_turn`` (0 = exact positions), grid offset drawn from
    ``seed``; ``velocity``: ``"differentiated"`` (backward difference, then a first-order
    filter of ``velocity_filter`` [s], 0 = none) or ``"exact"`` (the plant's)."""

    counts_per_turn: float = 0.0
    velocity: str = "differentiated"
    velocity_filter: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        _nonneg("sensors.counts_per_turn", self.counts_per_turn)
        _nonneg("sensors.velocity_filter", self.velocity_filter)
        if self.velocity not in ARM_VELOCITY:
            raise ConfigError(f"sensors.velocity must be one of {ARM_VELOCITY}")
        if self.seed < 0:
            raise ConfigError(f"sensors.seed must be >= 0, got {self.seed!r}")


@dataclass(frozen=True)
class ArmObserverConfig:
    """Diagonal gains ``K`` (n,) [1/s] of eq. (5)."""

    K: tuple[float, ...]


@dataclass(frozen=True)
class ArmDetectionConfig:
    """Per-joint ``thresholds`` (n,) [N·m] and ``arming_delay`` [s]."""

    thresholds: tuple[float, ...]
    arming_delay: float = 0.0

    def __post_init__(self) -> None:
        _nonneg("detection.arming_delay", self.arming_delay)


@dataclass(frozen=True)
class ArmFreeMotionConfig:
    """Computed-torque tracking gains ``Kp`` (n,) [1/s²] and ``Kd`` (n,) [1/s];
    ``on_detection``: ``"continue"`` the trajectory or ``"stop"``: brake along the path
    with constant deceleration to rest in ``stop_time`` [s] (a controlled stop, as industrial
    arms do; the arm travels ``ṡ_det · stop_time / 2`` of path after the detection)."""

    Kp: tuple[float, ...]
    Kd: tuple[float, ...]
    on_detection: str = "continue"
    stop_time: float = 0.1

    def __post_init__(self) -> None:
        _pos("free_motion.stop_time", self.stop_time)
        if self.on_detection not in ON_DETECTION:
            raise ConfigError(
                f"free_motion.on_detection must be one of {ON_DETECTION}, got {self.on_detection!r}"
            )


ON_DETECTION = ("continue", "stop")


@dataclass(frozen=True)
class ArmHybridConfig:
    """n-joint hybrid law (eq. 15–17): ``f_d`` [N·m]; ``s_d`` has ``s_amplitude``
    ``sin(2π s_frequency (t − t_sw))`` [rad/s] in tangent component ``s_component`` and 0 in
    the others; gains and the direction floor ``r_min`` [N·m]. ``residual_filter`` [s]: a
    first-order low-pass on the residual the law reads (0 = none). The force loop of eq. (17)
    has no damping of its own (``m s³ + K_Pf k s + K_If k`` with the exact contact force);
    the lag of eq. (7) supplies ``(1 − K_Pf) k / K``, which suffices in the paper's soft
    contact but not with a stiff one and a fast observer, hence this filter."""

    f_d: float
    K_Ps: float
    K_Is: float
    K_Pf: float
    K_If: float
    r_min: float
    s_amplitude: float = 0.0
    s_frequency: float = 0.0
    s_component: int = 0
    residual_filter: float = 0.0

    def __post_init__(self) -> None:
        _nonneg("hybrid.residual_filter", self.residual_filter)
        for name in ("f_d", "K_Ps", "K_Is", "K_Pf", "K_If", "r_min"):
            _pos(f"hybrid.{name}", getattr(self, name))
        _nonneg("hybrid.s_amplitude", self.s_amplitude)
        _nonneg("hybrid.s_frequency", self.s_frequency)

    def gains(self) -> HybridGains:
        """The core controller's gains."""
        return HybridGains(self.K_Ps, self.K_Is, self.K_Pf, self.K_If, self.r_min)


@dataclass(frozen=True)
class ArmReportConfig:
    """Identification uses the mean over the last ``identify_window`` [s] of the run
    (quasi-static contact); location candidates every ``location_spacing`` [m]; candidates
    farther than ``location_radius`` [m] from the best that explain the residual within
    ``location_tolerance`` × ‖r‖ make the location ambiguous; hybrid statistics start
    ``settle_after_switch`` [s] after the switch."""

    identify_window: float = 0.3
    location_spacing: float = 0.005
    location_radius: float = 0.03
    location_tolerance: float = 0.02
    settle_after_switch: float = 2.0

    def __post_init__(self) -> None:
        for name in ("identify_window", "location_spacing", "location_radius"):
            _pos(f"report.{name}", getattr(self, name))
        _nonneg("report.location_tolerance", self.location_tolerance)
        _nonneg("report.settle_after_switch", self.settle_after_switch)


@dataclass(frozen=True)
class _ObstacleTable:
    type: str
    center: tuple[float, float, float]
    stiffness: float = field(metadata=ALLOW_INF)  # N/m; inf: fixed in the world
    radius: float = 0.0
    half_size: tuple[float, float, float] = (0.0, 0.0, 0.0)
    damping: float = 0.0
    mass: float = 0.1

    def build(self, path: str) -> Obstacle:
        try:
            if self.type == "sphere":
                return SphereObstacle(
                    self.center, self.radius, self.stiffness, self.damping, self.mass
                )
            if self.type == "box":
                return BoxObstacle(
                    self.center, self.half_size, self.stiffness, self.damping, self.mass
                )
        except ValueError as exc:
            raise ConfigError(f"{path}: {exc}") from exc
        raise ConfigError(f"{path}.type must be 'sphere' or 'box', got {self.type!r}")


@dataclass(frozen=True)
class ArmScenario:
    """A complete closed-loop experiment on a URDF arm with MuJoCo as the plant."""

    name: str
    urdf: Path
    robot: ArmRobotConfig
    simulation: ArmSimulationConfig
    trajectory: TrajectoryConfig
    sensors: ArmSensorConfig
    observer: ArmObserverConfig
    detection: ArmDetectionConfig
    free_motion: ArmFreeMotionConfig
    obstacles: tuple[Obstacle, ...]
    supervisor: SupervisorConfig | None = None
    hybrid: ArmHybridConfig | None = None
    report: ArmReportConfig = field(default_factory=ArmReportConfig)

    def check_joints(self, n: int) -> None:
        """Every per-joint array must have ``n`` entries (``n`` = unlocked joints)."""
        arrays = {
            "simulation.q0": self.simulation.q0,
            "trajectory.q_goal": self.trajectory.q_goal,
            "observer.K": self.observer.K,
            "detection.thresholds": self.detection.thresholds,
            "free_motion.Kp": self.free_motion.Kp,
            "free_motion.Kd": self.free_motion.Kd,
        }
        for key, values in arrays.items():
            if len(values) != n:
                raise ConfigError(
                    f"{key} must have {n} entries (unlocked joints), got {len(values)}"
                )
            if key not in ("simulation.q0", "trajectory.q_goal") and any(not v > 0 for v in values):
                raise ConfigError(f"{key} must be > 0 in every entry, got {list(values)}")
        if self.hybrid is not None and not 0 <= self.hybrid.s_component < n - 1:
            raise ConfigError(f"hybrid.s_component must be in 0..{n - 2}")


def resolve_urdf(spec: str, base: Path) -> Path:
    """``"example-robot-data:<path>"`` or a path relative to ``base`` → existing file."""
    if spec.startswith(EXAMPLE_ROBOT_DATA):
        from sensorless.robots import example_robot_data_urdf

        try:
            return example_robot_data_urdf(spec[len(EXAMPLE_ROBOT_DATA) :])
        except FileNotFoundError as exc:
            raise ConfigError(f"robot.urdf: {exc}") from exc
    path = (base / spec).resolve()
    if not path.is_file():
        raise ConfigError(f"robot.urdf: no file {path}")
    return path


_TABLES: dict[str, type] = {
    "robot": ArmRobotConfig,
    "simulation": ArmSimulationConfig,
    "trajectory": TrajectoryConfig,
    "sensors": ArmSensorConfig,
    "observer": ArmObserverConfig,
    "detection": ArmDetectionConfig,
    "free_motion": ArmFreeMotionConfig,
    "supervisor": SupervisorConfig,
    "hybrid": ArmHybridConfig,
    "report": ArmReportConfig,
}
_OPTIONAL = {"supervisor", "hybrid", "report", "sensors"}


def arm_scenario_from_dict(data: dict[str, Any], base: Path) -> ArmScenario:
    """Validate a parsed TOML document (``kind = "urdf_arm"``); ``base`` resolves paths."""
    if data.get("kind") != "urdf_arm":
        raise ConfigError(f"kind must be 'urdf_arm', got {data.get('kind')!r}")
    kwargs = build_document(data, _TABLES, _OPTIONAL, _ObstacleTable, extra_keys=("kind",))
    if ("hybrid" in kwargs) != ("supervisor" in kwargs):
        raise ConfigError("[hybrid] and [supervisor] go together: give both or neither")
    kwargs["urdf"] = resolve_urdf(kwargs["robot"].urdf, base)
    return ArmScenario(**kwargs)


def is_arm_scenario(data: dict[str, Any]) -> bool:
    """Whether a parsed scenario file is a URDF-arm scenario (``kind = "urdf_arm"``)."""
    return data.get("kind") == "urdf_arm"


def load_arm_scenario(path: str | Path) -> ArmScenario:
    """Read and validate a URDF-arm scenario file."""
    path = Path(path)
    return arm_scenario_from_dict(read_toml(path), path.resolve().parent)


def quintic(t: float, t0: float, T: float) -> tuple[float, float, float]:
    """Normalized quintic ``s, ṡ [1/s], s̈ [1/s²]`` at ``t`` [s] for a move from ``t0`` of
    length ``T`` [s]: ``s = 10u³ − 15u⁴ + 6u⁵``, ``u = (t − t0)/T`` clipped to [0, 1]."""
    u = min(max((t - t0) / T, 0.0), 1.0)
    s = u**3 * (10.0 - 15.0 * u + 6.0 * u**2)
    sd = 30.0 * u**2 * (1.0 - u) ** 2 / T
    sdd = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / T**2
    return s, sd, sdd


__all__ = [
    "ArmScenario",
    "arm_scenario_from_dict",
    "is_arm_scenario",
    "load_arm_scenario",
    "quintic",
]
