"""The tables of a scenario file (see :mod:`sensorless.sim.scenario`), each validated into a
frozen dataclass on its own; an error names the key as ``table.key``."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sensorless.config import ALLOW_INF, FLAT, ConfigError
from sensorless.core.detection import CollisionBehavior
from sensorless.core.monitor import ON_COLLISION
from sensorless.core.pinocchio_model import JointFriction
from sensorless.core.reactions import ReactionSettings
from sensorless.core.robot import Payload
from sensorless.sim.obstacles import BoxObstacle, CircleObstacle, Obstacle, SphereObstacle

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
class PlantConfig:
    """``[plant]``: ``kind`` ``"rk4"`` (the planar 2R's own RK4 plant and compliant circles)
    or ``"mujoco"`` (semi-implicit Euler); ``step`` [s], a divisor of the control period.

    What the plant has and the robot's model does not (model error, MuJoCo only), in the
    robot's own schemas (:mod:`sensorless.core.robot`): ``[plant.friction]``, a
    :class:`~sensorless.core.pinocchio_model.JointFriction` (viscous, coulomb, load, offset,
    scale), and ``[plant.payload]``, a :class:`~sensorless.core.robot.Payload`."""

    kind: str
    step: float
    friction: JointFriction | None = None
    payload: Payload | None = None

    def __post_init__(self) -> None:
        _choice("plant.kind", self.kind, PLANTS)
        _pos("plant.step", self.step)
        if self.kind == "rk4" and self.model_error:
            raise ConfigError(
                "plant.payload and plant.friction are for kind = 'mujoco' (the rk4 plant is the"
                " paper's exact 2R)"
            )

    @property
    def model_error(self) -> bool:
        """Whether the plant differs from the robot's model (a payload or friction)."""
        fr = self.friction
        return bool(
            (self.payload is not None and self.payload.mass > 0)
            or (fr is not None and any((*fr.viscous, *fr.coulomb, *fr.load, *fr.offset)))
        )


@dataclass(frozen=True)
class HitConfig:
    """``[hit]``: place obstacle ``obstacle`` (0-based) so that link ``link`` (1-based joint
    that moves it) runs into it on the planned path, at ``time`` (fraction of the move, in
    (0, 1)); ``point`` in [0, 1) picks the surface point among those whose velocity is
    within 60° of their outward normal, in order of their normal speed (0: the fastest; the
    next admissible one if that one is not clear of the other links); the move time is
    rescaled so that the point's normal speed is ``speed`` [m/s] (0: keep ``move_time``);
    ``after`` [s] > 0 sets the duration to the hit time plus it (0: keep the duration);
    the obstacle's surface sits ``gap`` [m] ahead of the point
    (:func:`sensorless.sim.hits.resolve_hit`)."""

    link: int
    time: float = 0.5
    point: float = 0.0
    speed: float = 0.0
    after: float = 0.0
    gap: float = 0.001
    obstacle: int = 0

    def __post_init__(self) -> None:
        if self.link < 1:
            raise ConfigError(f"hit.link must be a joint number >= 1, got {self.link!r}")
        if not 0.0 < self.time < 1.0:
            raise ConfigError(
                f"hit.time must be in (0, 1) (fraction of the move), got {self.time!r}"
            )
        if not 0.0 <= self.point < 1.0:
            raise ConfigError(f"hit.point must be in [0, 1), got {self.point!r}")
        for key in ("speed", "after", "gap"):
            _nonneg(f"hit.{key}", getattr(self, key))
        if self.obstacle < 0:
            raise ConfigError(f"hit.obstacle must be >= 0, got {self.obstacle!r}")


MAX_SAMPLES = 10_000_000  # control samples of one run (2.8 h at 1 kHz)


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
        periods = self.duration / self.control_period
        if periods > MAX_SAMPLES:
            raise ConfigError(
                f"simulation.duration ({self.duration:g} s) is {periods:.3g} control periods; at"
                f" most {MAX_SAMPLES:.0e} (the run's log is held in memory):"
                f" simulation.duration <= {MAX_SAMPLES * self.control_period:g} s"
            )
        if abs(periods - round(periods)) > 1e-9 * periods:
            raise ConfigError(
                f"simulation.duration ({self.duration} s) must be a whole number of"
                f" control_period ({self.control_period} s), got {periods:.6g}"
            )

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
        if self.velocity == "exact" and self.velocity_filter > 0:
            raise ConfigError(
                "sensors.velocity_filter filters a differentiated velocity: with"
                " velocity = 'exact' there is nothing to filter (remove it)"
            )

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
    ``collision_factor`` × it (1: one level, the paper's); ``arming_delay`` [s].

    libfranka's collision behaviour instead (:class:`~sensorless.core.CollisionBehavior`):
    ``upper_thresholds`` (n,) [N·m], the collision level of the nominal phase, and
    optionally ``acceleration_thresholds`` and ``acceleration_upper_thresholds`` (n,) [N·m],
    the two levels while ``‖q̈‖ > acceleration_phase`` [rad/s²] (default: the nominal ones).
    """

    thresholds: tuple[float, ...]
    collision_factor: float = 1.0
    arming_delay: float = 0.0
    upper_thresholds: tuple[float, ...] = ()
    acceleration_thresholds: tuple[float, ...] = ()
    acceleration_upper_thresholds: tuple[float, ...] = ()
    acceleration_phase: float = 1.0

    def __post_init__(self) -> None:
        if not self.collision_factor >= 1.0:
            raise ConfigError(
                f"detection.collision_factor must be >= 1, got {self.collision_factor!r}"
            )
        _nonneg("detection.arming_delay", self.arming_delay)
        _pos("detection.acceleration_phase", self.acceleration_phase)
        behaviour = self.acceleration_thresholds or self.acceleration_upper_thresholds
        if behaviour and not self.upper_thresholds:
            raise ConfigError(
                "detection.acceleration_thresholds need detection.upper_thresholds (the"
                " nominal collision level)"
            )
        if self.upper_thresholds and self.collision_factor != 1.0:
            raise ConfigError(
                "detection.upper_thresholds and detection.collision_factor are two ways to"
                " give the collision level: give one"
            )

    def behaviour(self, n: int) -> CollisionBehavior | None:
        """libfranka's collision behaviour if ``upper_thresholds`` is given (errors name the
        key), else ``None``."""
        if not self.upper_thresholds:
            return None
        lower_acc = self.acceleration_thresholds or self.thresholds
        upper_acc = self.acceleration_upper_thresholds or self.upper_thresholds
        nominal = {"lower": "thresholds", "upper": "upper_thresholds"}
        acceleration = {  # a level not given is the nominal one: name what the user wrote
            "lower": "acceleration_thresholds" if self.acceleration_thresholds else "thresholds",
            "upper": "acceleration_upper_thresholds"
            if self.acceleration_upper_thresholds
            else "upper_thresholds",
        }
        checks = (  # the nominal pair alone first, then the acceleration pair
            (self.thresholds, self.upper_thresholds, nominal),
            (lower_acc, upper_acc, acceleration),
        )
        for lower, upper, keys in checks:
            try:
                CollisionBehavior(np.array(lower), np.array(upper), np.array(lower),
                                  np.array(upper), n, self.acceleration_phase)  # fmt: skip
            except ValueError as exc:
                message = str(exc)
                for phase in ("acceleration", "nominal"):
                    message = message.replace(f"lower_{phase}", f"detection.{keys['lower']}")
                    message = message.replace(f"upper_{phase}", f"detection.{keys['upper']}")
                raise ConfigError(message) from None
        return CollisionBehavior(
            np.array(lower_acc), np.array(upper_acc), np.array(self.thresholds),
            np.array(self.upper_thresholds), n, self.acceleration_phase,
        )  # fmt: skip


RENAMED_REACTIONS = {  # names of before the reactions, and what to write now
    "continue": "is now 'none' (with a [hybrid] table, also hybrid.after = 'none')",
    "stop": "is now 'stop2' (with a [hybrid] table, also hybrid.after = 'stop2')",
    "hybrid": "is now 'stop2' with hybrid.after = 'stop2' in the [hybrid] table",
}


@dataclass(frozen=True)
class FreeMotionConfig:
    """``[free_motion]``: computed-torque gains ``Kp`` (n,) [1/s²], ``Kd`` (n,) [1/s];
    ``on_collision``: the reaction to a latched collision (:mod:`sensorless.core.reactions`:
    ``none``, ``stop0``, ``stop1``, ``stop2``, ``floating``, ``torque_reflex``,
    ``admittance``, ``reversal``; a ``[hybrid]`` phase follows ``none`` or ``stop2``, which
    its ``after`` names); the keys of :class:`~sensorless.core.reactions.ReactionSettings`
    (``stop_time`` [s], ``reflex_gain`` [-], ``admittance_gain`` [rad/(N·m·s)],
    ``retract_speed`` [rad/s], ``reverse_time`` [s], ``reflex_damping`` [1/s]) in the same
    table."""

    Kp: tuple[float, ...]
    Kd: tuple[float, ...]
    on_collision: str = "none"
    reaction: ReactionSettings = field(default_factory=ReactionSettings, metadata=FLAT)

    def __post_init__(self) -> None:
        renamed = RENAMED_REACTIONS.get(self.on_collision)
        if renamed is not None:
            raise ConfigError(f"free_motion.on_collision = {self.on_collision!r} {renamed}")
        _choice("free_motion.on_collision", self.on_collision, ON_COLLISION)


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
    expect_contact: bool = True  # False: a free-motion run, no ``never_touched`` warning

    def __post_init__(self) -> None:
        for name in ("identify_window", "location_spacing", "location_radius"):
            _pos(f"report.{name}", getattr(self, name))
        _nonneg("report.settle_after_switch", self.settle_after_switch)
        _nonneg("report.location_tolerance", self.location_tolerance)


@dataclass(frozen=True)
class ObstacleTable:
    type: str
    center: tuple[float, ...]
    stiffness: float = field(metadata=ALLOW_INF)  # N/m; inf: fixed (MuJoCo obstacles)
    radius: float = 0.0
    half_size: tuple[float, float, float] = (0.0, 0.0, 0.0)
    damping: float = 0.0
    mass: float = 0.1

    def build(self, path: str) -> Obstacle:
        center: Any = self.center  # length checked by each obstacle type
        size_key = {"circle": "radius", "sphere": "radius", "box": "half_size"}.get(self.type)
        for key in ("radius", "half_size"):
            if (
                size_key is not None
                and key != size_key
                and getattr(self, key) != getattr(ObstacleTable, key)
            ):
                raise ConfigError(
                    f"{path}.{key} is not a key of type = {self.type!r} (its size is {size_key})"
                )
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
