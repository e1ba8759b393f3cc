"""One scenario schema for every robot and plant, validated into frozen dataclasses.

A scenario file (TOML) has the tables::

    name = "…"
    [robot]        model = "planar2r" (+ optional [robot.planar2r] parameters)
                   or urdf = "<path relative to the file>" | "example-robot-data:<path>",
                   locked_joints = {name = value}, gravity = [x, y, z] (m/s², URDF only)
    [plant]        kind = "rk4" (planar 2R, own contact) | "mujoco" (any URDF); step [s]
    [simulation]   duration, control_period [s]; q0, qd0 (n,) [rad, rad/s]
    [motion]       q_goal (n,) [rad]; t_start, move_time [s] (0: set point, regulation)
    [sensors]      counts_per_turn (n,) (absent: exact positions), random_offsets, seed,
                   velocity = "differentiated" | "exact", velocity_filter [s]
    [observer]     K (n,) [1/s]; residual_filter [s] (before detection and control)
    [detection]    thresholds (n,) [N·m], collision_factor, arming_delay [s]
    [free_motion]  Kp (n,) [1/s²], Kd (n,) [1/s]; on_collision = "continue" | "stop",
                   stop_time [s]
    [supervisor]   optional: v_thres, dwell, test (and then [hybrid])
    [hybrid]       optional: f_d, gains, s_d, force_filter (needs [supervisor])
    [report]       optional: windows of the summary
    [[obstacles]]  type = "circle" (2R plane) | "sphere" | "box", center, size, stiffness,
                   damping, mass

Loading resolves the robot, counts its joints ``n`` and checks every per-joint array against
it, so that a :class:`Scenario` that exists is valid (``dataclasses.replace`` re-checks).
Every error is a :class:`~sensorless.config.ConfigError` naming the key.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sensorless.config import ALLOW_INF, ConfigError, build_table, read_toml
from sensorless.core.control import HybridGains, HybridTask
from sensorless.core.monitor import ON_COLLISION
from sensorless.core.planar2r import Planar2RParams
from sensorless.core.supervisor import SupervisorConfig
from sensorless.sim.obstacles import BoxObstacle, CircleObstacle, Obstacle, SphereObstacle

EXAMPLE_ROBOT_DATA = "example-robot-data:"
MODELS = ("planar2r",)
PLANTS = ("rk4", "mujoco")
VELOCITY = ("differentiated", "exact")


def _pos(path: str, value: float) -> None:
    if not value > 0:
        raise ConfigError(f"{path} must be > 0, got {value!r}")


def _nonneg(path: str, value: float) -> None:
    if not value >= 0:
        raise ConfigError(f"{path} must be >= 0, got {value!r}")


def _choice(path: str, value: str, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ConfigError(f"{path} must be one of {allowed}, got {value!r}")


@dataclass(frozen=True)
class RobotConfig:
    """``[robot]``: exactly one of ``model`` (an analytic model: ``"planar2r"``, the paper's
    arm, parameters in ``[robot.planar2r]``) or ``urdf``; ``locked_joints`` name → value
    [rad or m] and ``gravity`` (3,) [m/s²] for URDF arms."""

    model: str = ""
    urdf: str = ""
    planar2r: Planar2RParams = field(default_factory=Planar2RParams)
    locked_joints: dict[str, float] = field(default_factory=dict)
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)

    def __post_init__(self) -> None:
        if bool(self.model) == bool(self.urdf):
            raise ConfigError("robot: give exactly one of model (e.g. 'planar2r') or urdf")
        if self.model:
            _choice("robot.model", self.model, MODELS)


@dataclass(frozen=True)
class PlantConfig:
    """``[plant]``: ``kind`` ``"rk4"`` (the planar 2R's own RK4 plant and compliant circles)
    or ``"mujoco"`` (semi-implicit Euler); ``step`` [s], a divisor of the control period."""

    kind: str
    step: float

    def __post_init__(self) -> None:
        _choice("plant.kind", self.kind, PLANTS)
        _pos("plant.step", self.step)


@dataclass(frozen=True)
class SimulationConfig:
    """``[simulation]``: ``duration``, ``control_period`` [s]; initial state ``q0`` (n,)
    [rad] and ``qd0`` (n,) [rad/s] (absent: at rest)."""

    duration: float
    control_period: float
    q0: tuple[float, ...]
    qd0: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        _pos("simulation.duration", self.duration)
        _pos("simulation.control_period", self.control_period)
        if self.duration < self.control_period:
            raise ConfigError("simulation.duration must be at least one control_period")

    @property
    def samples(self) -> int:
        """Control samples, ``t = 0 … duration``."""
        return round(self.duration / self.control_period) + 1


@dataclass(frozen=True)
class MotionConfig:
    """``[motion]``: quintic move from ``simulation.q0`` to ``q_goal`` (n,) [rad] starting at
    ``t_start`` [s], lasting ``move_time`` [s]; ``move_time = 0`` regulates to ``q_goal``."""

    q_goal: tuple[float, ...]
    t_start: float = 0.0
    move_time: float = 0.0

    def __post_init__(self) -> None:
        _nonneg("motion.t_start", self.t_start)
        _nonneg("motion.move_time", self.move_time)


@dataclass(frozen=True)
class SensorConfig:
    """``[sensors]``: encoders of ``counts_per_turn`` (n,) (absent: exact positions), grid
    offset within one count drawn from ``seed`` when ``random_offsets``; ``velocity``:
    ``"differentiated"`` (backward difference through a first-order filter of
    ``velocity_filter`` [s], 0 = none) or ``"exact"`` (the plant's)."""

    counts_per_turn: tuple[float, ...] = ()
    random_offsets: bool = True
    seed: int = 0
    velocity: str = "differentiated"
    velocity_filter: float = 0.0

    def __post_init__(self) -> None:
        if any(not c > 0 for c in self.counts_per_turn):
            raise ConfigError(
                "sensors.counts_per_turn must be > 0 in every entry,"
                f" got {list(self.counts_per_turn)}"
            )
        if self.seed < 0:
            raise ConfigError(f"sensors.seed must be >= 0, got {self.seed!r}")
        _choice("sensors.velocity", self.velocity, VELOCITY)
        _nonneg("sensors.velocity_filter", self.velocity_filter)

    @property
    def resolution(self) -> tuple[float, ...]:
        """Encoder count size per joint [rad] (empty: exact)."""
        return tuple(2.0 * math.pi / c for c in self.counts_per_turn)


@dataclass(frozen=True)
class ObserverConfig:
    """``[observer]``: diagonal gains ``K`` (n,) [1/s] of eq. (5); ``residual_filter`` [s]:
    a first-order low-pass on the residual before detection, isolation and control."""

    K: tuple[float, ...]
    residual_filter: float = 0.0

    def __post_init__(self) -> None:
        _nonneg("observer.residual_filter", self.residual_filter)


@dataclass(frozen=True)
class DetectionConfig:
    """``[detection]``: contact level per joint ``thresholds`` (n,) [N·m]; collision level
    ``collision_factor`` × it (1: one level, the paper's); ``arming_delay`` [s]."""

    thresholds: tuple[float, ...]
    collision_factor: float = 1.0
    arming_delay: float = 0.0

    def __post_init__(self) -> None:
        if not self.collision_factor >= 1.0:
            raise ConfigError(
                f"detection.collision_factor must be >= 1, got {self.collision_factor!r}"
            )
        _nonneg("detection.arming_delay", self.arming_delay)


@dataclass(frozen=True)
class FreeMotionConfig:
    """``[free_motion]``: computed-torque gains ``Kp`` (n,) [1/s²], ``Kd`` (n,) [1/s];
    ``on_collision``: ``"continue"`` the motion or ``"stop"`` along the path, at constant
    deceleration, in ``stop_time`` [s]."""

    Kp: tuple[float, ...]
    Kd: tuple[float, ...]
    on_collision: str = "continue"
    stop_time: float = 0.1

    def __post_init__(self) -> None:
        _choice("free_motion.on_collision", self.on_collision, ON_COLLISION)
        _pos("free_motion.stop_time", self.stop_time)


@dataclass(frozen=True)
class HybridConfig:
    """``[hybrid]``: see :class:`~sensorless.core.control.HybridTask` (``f_d`` [N·m], eq. 17
    gains, direction floor ``r_min`` [N·m], ``s_d`` amplitude [rad/s] and frequency [Hz] in
    tangent component ``s_component``, ``force_filter`` [s])."""

    f_d: float
    K_Ps: float
    K_Is: float
    K_Pf: float
    K_If: float
    r_min: float
    s_amplitude: float = 0.0
    s_frequency: float = 0.0
    s_component: int = 0
    force_filter: float = 0.0

    def task(self) -> HybridTask:
        """The core controller's task."""
        gains = HybridGains(self.K_Ps, self.K_Is, self.K_Pf, self.K_If, self.r_min)
        return HybridTask(
            gains, self.f_d, self.s_amplitude, self.s_frequency, self.s_component, self.force_filter
        )

    def __post_init__(self) -> None:
        for name in ("f_d", "K_Ps", "K_Is", "K_Pf", "K_If", "r_min"):
            _pos(f"hybrid.{name}", getattr(self, name))
        for name in ("s_amplitude", "s_frequency", "force_filter"):
            _nonneg(f"hybrid.{name}", getattr(self, name))
        try:
            self.task()
        except ValueError as exc:
            raise ConfigError(f"[hybrid] {exc}") from exc


@dataclass(frozen=True)
class ReportConfig:
    """``[report]``: hybrid statistics from ``settle_after_switch`` [s] after the switch;
    without a switch, identification over the last ``identify_window`` [s] of the run;
    contact-location candidates every ``location_spacing`` [m], ambiguous when a candidate
    farther than ``location_radius`` [m] explains ``r`` within ``location_tolerance`` ‖r‖."""

    settle_after_switch: float = 2.0
    identify_window: float = 0.3
    location_spacing: float = 0.005
    location_radius: float = 0.03
    location_tolerance: float = 0.02

    def __post_init__(self) -> None:
        for name in ("identify_window", "location_spacing", "location_radius"):
            _pos(f"report.{name}", getattr(self, name))
        _nonneg("report.settle_after_switch", self.settle_after_switch)
        _nonneg("report.location_tolerance", self.location_tolerance)


@dataclass(frozen=True)
class _ObstacleTable:
    type: str
    center: tuple[float, ...]
    stiffness: float = field(metadata=ALLOW_INF)  # N/m; inf: fixed (MuJoCo obstacles)
    radius: float = 0.0
    half_size: tuple[float, float, float] = (0.0, 0.0, 0.0)
    damping: float = 0.0
    mass: float = 0.1

    def build(self, path: str) -> Obstacle:
        center: Any = self.center  # length checked by each obstacle type
        try:
            if self.type == "circle":
                if not math.isfinite(self.stiffness):
                    raise ValueError("circle stiffness must be finite (its contact is a spring)")
                return CircleObstacle(center, self.radius, self.stiffness, self.damping, self.mass)
            if self.type == "sphere":
                return SphereObstacle(center, self.radius, self.stiffness, self.damping, self.mass)
            if self.type == "box":
                return BoxObstacle(center, self.half_size, self.stiffness, self.damping, self.mass)
        except ValueError as exc:
            raise ConfigError(f"{path}: {exc}") from exc
        raise ConfigError(f"{path}.type must be 'circle', 'sphere' or 'box', got {self.type!r}")


PAPER_2R = Planar2RParams()


@dataclass(frozen=True)
class Scenario:
    """A complete closed-loop experiment, valid by construction (module docstring).

    ``n`` is the robot's number of (unlocked) joints and ``urdf`` the resolved URDF path of
    a URDF robot (None for an analytic model).
    """

    name: str
    n: int
    urdf: Path | None
    robot: RobotConfig
    plant: PlantConfig
    simulation: SimulationConfig
    motion: MotionConfig
    sensors: SensorConfig
    observer: ObserverConfig
    detection: DetectionConfig
    free_motion: FreeMotionConfig
    obstacles: tuple[Obstacle, ...]
    supervisor: SupervisorConfig | None = None
    hybrid: HybridConfig | None = None
    report: ReportConfig = field(default_factory=ReportConfig)

    def __post_init__(self) -> None:
        n = self.n
        per_joint = {
            "simulation.q0": self.simulation.q0,
            "motion.q_goal": self.motion.q_goal,
            "observer.K": self.observer.K,
            "detection.thresholds": self.detection.thresholds,
            "free_motion.Kp": self.free_motion.Kp,
            "free_motion.Kd": self.free_motion.Kd,
        }
        optional = {
            "simulation.qd0": self.simulation.qd0,
            "sensors.counts_per_turn": self.sensors.counts_per_turn,
        }
        per_joint.update({k: v for k, v in optional.items() if v})
        for key, values in per_joint.items():
            if len(values) != n:
                raise ConfigError(f"{key} must have {n} entries (one per joint), got {len(values)}")
        for key in ("observer.K", "detection.thresholds", "free_motion.Kp", "free_motion.Kd"):
            if any(not v > 0 for v in per_joint[key]):
                raise ConfigError(f"{key} must be > 0 in every entry, got {list(per_joint[key])}")
        sim, plant = self.simulation, self.plant
        ratio = sim.control_period / plant.step
        if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-9 * ratio:
            raise ConfigError(
                f"simulation.control_period ({sim.control_period}) must be a whole number of"
                f" plant.step ({plant.step})"
            )
        if not self.obstacles:
            raise ConfigError("obstacles must be a non-empty array of tables [[obstacles]]")
        planar = self.robot.model == "planar2r"
        if plant.kind == "rk4":
            if not planar:
                raise ConfigError("plant.kind = 'rk4' simulates robot.model = 'planar2r' only")
            for i, o in enumerate(self.obstacles):
                if not isinstance(o, CircleObstacle):
                    raise ConfigError(f"obstacles[{i}]: the rk4 plant takes type = 'circle'")
        else:
            for i, o in enumerate(self.obstacles):
                if isinstance(o, CircleObstacle) and not planar:
                    raise ConfigError(f"obstacles[{i}]: type = 'circle' is for the planar 2R")
            if planar and dataclasses.replace(self.robot.planar2r, g0=PAPER_2R.g0) != PAPER_2R:
                raise ConfigError(
                    "plant.kind = 'mujoco' with robot.model = 'planar2r' simulates"
                    " robots/planar_2r.urdf: [robot.planar2r] must keep the paper's parameters"
                    " (only g0 may change)"
                )
        if self.free_motion.on_collision == "stop" and self.motion.move_time == 0.0:
            raise ConfigError(
                "free_motion.on_collision = 'stop' needs a motion (motion.move_time > 0)"
            )
        if (self.hybrid is None) != (self.supervisor is None):
            raise ConfigError("[hybrid] and [supervisor] go together: give both or neither")
        if self.hybrid is not None and not 0 <= self.hybrid.s_component < n - 1:
            raise ConfigError(
                f"hybrid.s_component must be in 0..{n - 2}, got {self.hybrid.s_component}"
            )

    @property
    def seed(self) -> int:
        """The sensor seed."""
        return self.sensors.seed


_TABLES: dict[str, type] = {
    "robot": RobotConfig,
    "plant": PlantConfig,
    "simulation": SimulationConfig,
    "motion": MotionConfig,
    "sensors": SensorConfig,
    "observer": ObserverConfig,
    "detection": DetectionConfig,
    "free_motion": FreeMotionConfig,
    "supervisor": SupervisorConfig,
    "hybrid": HybridConfig,
    "report": ReportConfig,
}
_OPTIONAL = {"sensors", "supervisor", "hybrid", "report"}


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


def count_joints(robot: RobotConfig, urdf: Path | None) -> int:
    """Number of unlocked joints of the robot (Pinocchio reads the URDF)."""
    if robot.model == "planar2r":
        return 2
    from sensorless.core.pinocchio_model import PinocchioModel

    if urdf is None:
        raise ConfigError("robot.urdf: not resolved")
    try:
        return PinocchioModel(urdf, robot.locked_joints, gravity=robot.gravity).n
    except ValueError as exc:
        raise ConfigError(f"robot: {exc}") from exc


def scenario_from_dict(data: dict[str, Any], base: Path) -> Scenario:
    """Validate a parsed scenario document; ``base`` is the folder paths resolve against."""
    allowed = {"name", "obstacles", *_TABLES}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ConfigError(f"unknown key {unknown[0]} (allowed: {', '.join(sorted(allowed))})")
    name = data.get("name")
    if not isinstance(name, str) or not name:
        raise ConfigError(f"name must be a non-empty string, got {name!r}")
    kwargs: dict[str, Any] = {"name": name}
    for key, cls in _TABLES.items():
        if key in data:
            kwargs[key] = build_table(cls, data[key], key)
        elif key not in _OPTIONAL:
            raise ConfigError(f"missing table [{key}]")
    robot: RobotConfig = kwargs["robot"]
    raw_robot = data["robot"]
    if robot.model and ({"gravity", "locked_joints"} & set(raw_robot)):
        raise ConfigError(
            "robot.gravity and robot.locked_joints are for URDF robots (planar2r: g0)"
        )
    if robot.urdf and "planar2r" in raw_robot:
        raise ConfigError("[robot.planar2r] is for robot.model = 'planar2r', not a URDF")
    obstacles = data.get("obstacles")
    if not isinstance(obstacles, list) or not obstacles:
        raise ConfigError("obstacles must be a non-empty array of tables [[obstacles]]")
    kwargs["obstacles"] = tuple(
        build_table(_ObstacleTable, o, f"obstacles[{i}]").build(f"obstacles[{i}]")
        for i, o in enumerate(obstacles)
    )
    urdf = resolve_urdf(robot.urdf, base) if robot.urdf else None
    kwargs["urdf"] = urdf
    kwargs["n"] = count_joints(robot, urdf)
    return Scenario(**kwargs)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file (paths inside resolve against its folder)."""
    path = Path(path)
    return scenario_from_dict(read_toml(path), path.resolve().parent)
