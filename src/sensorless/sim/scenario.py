"""One scenario schema for every robot and plant, validated into frozen dataclasses.

A scenario file (TOML) has the tables::

    name = "…"
    [robot]        the robot (:mod:`sensorless.core.robot`): model = "planar2r" (+ optional
                   [robot.planar2r] parameters) or urdf = "<path relative to the file>" |
                   "example-robot-data:<path>", locked_joints, gravity, armature,
                   effort_limits; with [friction] and [[payloads]] (what the model knows)
    [plant]        kind = "rk4" (planar 2R, own contact) | "mujoco" (any URDF); step [s];
                   [plant.friction], [plant.payload]: what the model does not know
    [simulation]   duration, control_period [s]; q0, qd0 (n,) [rad, rad/s]
    [motion]       q_goal (n,) [rad]; t_start, move_time [s] (0: set point, regulation)
    [sensors]      counts_per_turn (n,) (absent: exact positions), random_offsets, seed,
                   velocity = "differentiated" | "exact", velocity_filter [s]
    [observer]     K (n,) [1/s]; residual_filter [s] (before detection and control)
    [detection]    thresholds (n,) [N·m], collision_factor, arming_delay [s]
    [free_motion]  Kp (n,) [1/s²], Kd (n,) [1/s]; on_collision = a reaction of
                   core.reactions, stop_time [s],
                   reflex_gain, admittance_gain, retract_speed, reverse_time
    [supervisor]   optional: v_thres, dwell, test (and then [hybrid])
    [hybrid]       optional: f_d, gains, s_d, force_filter (needs [supervisor])
    [report]       optional: windows of the summary
    [hit]          optional: place an obstacle where a link's surface point runs into it on
                   the planned path (link, time, point, speed, after; :mod:`sensorless.sim.hits`)
    [[obstacles]]  type = "circle" (2R plane) | "sphere" | "box", center, size, stiffness,
                   damping, mass

Loading resolves the robot, counts its joints ``n`` and checks every per-joint array against
it, so that a :class:`Scenario` that exists is valid (``dataclasses.replace`` re-checks).
Every error is a :class:`~sensorless.config.ConfigError` naming the key.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pinocchio as pin

from sensorless.config import ConfigError, build_table, read_toml
from sensorless.core.control import HybridTask
from sensorless.core.observer import MAX_K_STEP
from sensorless.core.planar2r import Planar2RParams
from sensorless.core.robot import (
    EXAMPLE_ROBOT_DATA,
    TABLES,
    RobotSpec,
    check_joint_count,
    resolve_urdf,
    robot_spec,
)
from sensorless.core.supervisor import SupervisorConfig
from sensorless.sim.obstacles import CircleObstacle, Obstacle, SphereObstacle
from sensorless.sim.scenario_tables import (
    DetectionConfig,
    FreeMotionConfig,
    HitConfig,
    MotionConfig,
    ObserverConfig,
    ObstacleTable,
    PlantConfig,
    ReportConfig,
    SensorConfig,
    SimulationConfig,
)

__all__ = [
    "DetectionConfig",
    "FreeMotionConfig",
    "HitConfig",
    "MotionConfig",
    "ObserverConfig",
    "PlantConfig",
    "ReportConfig",
    "Scenario",
    "SensorConfig",
    "SimulationConfig",
    "load_scenario",
    "scenario_from_dict",
]

__all__ += ["EXAMPLE_ROBOT_DATA", "resolve_urdf"]

PAPER_2R = Planar2RParams()


@dataclass(frozen=True)
class Scenario:
    """A complete closed-loop experiment, valid by construction (module docstring).

    ``n``, the robot's number of (unlocked) joints, is counted from its URDF, not given.
    """

    name: str
    robot: RobotSpec
    plant: PlantConfig
    simulation: SimulationConfig
    motion: MotionConfig
    sensors: SensorConfig
    observer: ObserverConfig
    detection: DetectionConfig
    free_motion: FreeMotionConfig
    obstacles: tuple[Obstacle, ...]
    supervisor: SupervisorConfig | None = None
    hybrid: HybridTask | None = None
    report: ReportConfig = field(default_factory=ReportConfig)
    hit: HitConfig | None = None
    n: int = field(init=False)

    def __post_init__(self) -> None:
        n = count_joints(self.robot)  # recounted on every replace: n cannot lie
        object.__setattr__(self, "n", n)
        check_joint_count(self.robot, n)
        payloads = {f"payloads[{i}]": p for i, p in enumerate(self.robot.payloads)}
        if self.plant.payload is not None:
            payloads["plant.payload"] = self.plant.payload
        if payloads and self.robot.path is not None:
            links, urdf = _urdf_facts(self.robot)[1], self.robot.path
            for key, p in payloads.items():
                if p.link not in links:
                    raise ConfigError(
                        f"{key}.link: {p.link!r} is not a link of {urdf.name}"
                        f" ({', '.join(sorted(links))})"
                    )
        if self.robot.links:
            raise ConfigError(
                "links: identified inertias are for the robot file of a real arm; a simulated"
                " arm is its URDF (the plant could not follow them)"
            )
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
            "plant.friction.viscous": self.plant.friction.viscous if self.plant.friction else (),
            "detection.upper_thresholds": self.detection.upper_thresholds,
            "detection.acceleration_thresholds": self.detection.acceleration_thresholds,
            "detection.acceleration_upper_thresholds": (
                self.detection.acceleration_upper_thresholds
            ),
        }
        per_joint.update({k: v for k, v in optional.items() if v})
        for key, values in per_joint.items():
            if len(values) != n:
                raise ConfigError(f"{key} must have {n} entries (one per joint), got {len(values)}")
        for key in ("observer.K", "detection.thresholds", "free_motion.Kp", "free_motion.Kd"):
            if any(not v > 0 for v in per_joint[key]):
                raise ConfigError(f"{key} must be > 0 in every entry, got {list(per_joint[key])}")
        self.detection.behaviour(n)  # lower above upper, named by key
        sim, plant = self.simulation, self.plant
        fast = [k for k in self.observer.K if k * sim.control_period > MAX_K_STEP]
        if fast:
            raise ConfigError(
                f"observer.K = {list(self.observer.K)} 1/s: K·T_s must be <= {MAX_K_STEP:g} at"
                f" simulation.control_period T_s = {sim.control_period:g} s (K <="
                f" {MAX_K_STEP / sim.control_period:g}; a time constant shorter than half a"
                " sample is noise, as analyze refuses it)"
            )
        ratio = sim.control_period / plant.step
        if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-9 * ratio:
            raise ConfigError(
                f"simulation.control_period ({sim.control_period}) must be a whole number of"
                f" plant.step ({plant.step})"
            )
        if ratio > MAX_SUBSTEPS:
            raise ConfigError(
                f"plant.step ({plant.step} s) gives {ratio:.3g} plant steps per control period;"
                f" at most {MAX_SUBSTEPS} (plant.step >= {sim.control_period / MAX_SUBSTEPS:g} s)"
            )
        if self.detection.arming_delay >= sim.duration:
            raise ConfigError(
                f"detection.arming_delay ({self.detection.arming_delay} s) must be shorter than"
                f" simulation.duration ({sim.duration} s): the run could detect nothing"
            )
        if not self.obstacles:
            raise ConfigError("obstacles must be a non-empty array of tables [[obstacles]]")
        planar = self.robot.analytic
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
        if self.hit is not None:
            self._check_hit(self.hit)
        if self.hybrid is not None and self.hybrid.after != self.free_motion.on_collision:
            raise ConfigError(
                f"hybrid.after = {self.hybrid.after!r} but free_motion.on_collision ="
                f" {self.free_motion.on_collision!r}: the hybrid phase follows the reaction"
                " after names; give them equal, or remove [hybrid] and [supervisor]"
            )
        if (self.hybrid is None) != (self.supervisor is None):
            raise ConfigError("[hybrid] and [supervisor] go together: give both or neither")
        if self.hybrid is not None and self.hybrid.gains.r_min > min(self.detection.thresholds):
            raise ConfigError(
                f"hybrid.r_min ({self.hybrid.gains.r_min} N·m) must not exceed the smallest contact"
                f" threshold ({min(self.detection.thresholds)} N·m): at the switch ‖r‖ may be"
                " that small, and the law could not trust the contact direction"
            )
        if self.hybrid is not None and len(set(self.observer.K)) > 1:
            raise ConfigError(
                "observer.K must be equal on every joint with [hybrid], got"
                f" {list(self.observer.K)}: eq. (11) takes r̂ = τ_c / ‖τ_c‖, true only when"
                " every residual has the same lag"
            )
        if self.hybrid is not None and not 0 <= self.hybrid.s_component < n - 1:
            raise ConfigError(
                f"hybrid.s_component must be in 0..{n - 2}, got {self.hybrid.s_component}"
            )

    def _check_hit(self, hit: HitConfig) -> None:
        if self.robot.analytic:
            raise ConfigError("[hit] places obstacles for URDF robots (robot.urdf)")
        if hit.link > self.n:
            raise ConfigError(f"hit.link must be in 1..{self.n}, got {hit.link}")
        if self.motion.move_time <= 0.0:
            raise ConfigError("[hit] is on the planned path: it needs motion.move_time > 0")
        if hit.obstacle >= len(self.obstacles):
            raise ConfigError(
                f"hit.obstacle must be in 0..{len(self.obstacles) - 1}, got {hit.obstacle}"
            )
        if not isinstance(self.obstacles[hit.obstacle], SphereObstacle):
            raise ConfigError(f"hit.obstacle: obstacles[{hit.obstacle}] must be a sphere")

    @property
    def urdf(self) -> Path | None:
        """The resolved URDF of a URDF robot (None for an analytic model)."""
        return self.robot.path

    @property
    def seed(self) -> int:
        """The sensor seed."""
        return self.sensors.seed


_TABLES: dict[str, type] = {
    "plant": PlantConfig,
    "simulation": SimulationConfig,
    "motion": MotionConfig,
    "sensors": SensorConfig,
    "observer": ObserverConfig,
    "detection": DetectionConfig,
    "free_motion": FreeMotionConfig,
    "supervisor": SupervisorConfig,
    "hybrid": HybridTask,
    "report": ReportConfig,
    "hit": HitConfig,
}
_OPTIONAL = {"sensors", "supervisor", "hybrid", "report", "hit"}


MAX_SUBSTEPS = 10_000  # plant steps per control period: beyond, a run would not end


def count_joints(robot: RobotSpec) -> int:
    """Number of unlocked joints of the robot (Pinocchio reads the URDF)."""
    if robot.analytic:
        return 2
    urdf = robot.path
    if urdf is None:
        raise ConfigError("robot.urdf: not resolved")
    if not urdf.is_file():
        raise ConfigError(f"robot: URDF not found: {urdf}")
    return _urdf_facts(robot)[0]


def _urdf_facts(robot: RobotSpec) -> tuple[int, frozenset[str]]:
    assert robot.path is not None
    try:
        stamp = robot.path.stat().st_mtime_ns
        return _read_urdf(robot.path, stamp, tuple(sorted(robot.locked_joints.items())))
    except (FileNotFoundError, ValueError, RuntimeError) as exc:
        raise ConfigError(f"robot: {exc}") from exc


@functools.lru_cache(maxsize=32)
def _read_urdf(
    urdf: Path, stamp: int, locked: tuple[tuple[str, float], ...]
) -> tuple[int, frozenset[str]]:
    """Joints and link names of ``urdf`` (as of modification time ``stamp``) with ``locked``
    removed: read once per process, since every ``dataclasses.replace`` of a scenario
    recounts them."""
    from sensorless.core.pinocchio_model import PinocchioModel

    model = PinocchioModel(urdf, dict(locked))
    links = frozenset(f.name for f in model.model.frames if f.type == pin.FrameType.BODY)
    return model.n, links


RENAMED_PLANT_KEYS = {  # the plant's model error before it took the robot's schemas
    "payload_mass": "plant.payload.mass (with plant.payload.link, the URDF link it is on)",
    "payload_com": "plant.payload.com",
    "viscous_friction": "plant.friction.viscous",
    "coulomb_friction": "plant.friction.coulomb",
}


def scenario_from_dict(data: dict[str, Any], base: Path, place_hit: bool = True) -> Scenario:
    """Validate a parsed scenario document; ``base`` is the folder paths resolve against;
    ``place_hit=False`` checks a ``[hit]`` table without placing its obstacle (a search)."""
    allowed = {"name", "obstacles", *TABLES, *_TABLES}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ConfigError(f"unknown key {unknown[0]} (allowed: {', '.join(sorted(allowed))})")
    name = data.get("name")
    if not isinstance(name, str) or not name:
        raise ConfigError(f"name must be a non-empty string, got {name!r}")
    plant = data.get("plant")
    for old, new in RENAMED_PLANT_KEYS.items():
        if isinstance(plant, dict) and old in plant:
            raise ConfigError(f"plant.{old} is now {new}: the robot's own schemas")
    kwargs: dict[str, Any] = {"name": name, "robot": robot_spec(data, base)}
    for key, cls in _TABLES.items():
        if key in data:
            kwargs[key] = build_table(cls, data[key], key)
        elif key not in _OPTIONAL:
            raise ConfigError(f"missing table [{key}]")
    obstacles = data.get("obstacles")
    if not isinstance(obstacles, list) or not obstacles:
        raise ConfigError("obstacles must be a non-empty array of tables [[obstacles]]")
    kwargs["obstacles"] = tuple(
        build_table(ObstacleTable, o, f"obstacles[{i}]").build(f"obstacles[{i}]")
        for i, o in enumerate(obstacles)
    )
    scenario = Scenario(**kwargs)
    if scenario.hit is not None and place_hit:
        from sensorless.sim.hits import resolve_hit

        scenario = resolve_hit(scenario)
    return scenario


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file (paths inside resolve against its folder)."""
    path = Path(path)
    return scenario_from_dict(read_toml(path), path.resolve().parent)
