"""The one closed loop of every scenario: plant → sensors → monitor → plant.

At sample ``k`` (``t_k = k T_s``) the sensors read the plant, the
:class:`~sensorless.core.monitor.CollisionMonitor` updates the residual with the torque
applied over ``[t_{k−1}, t_k]``, classifies, switches phase and returns ``τ_k``, which the
plant holds over ``[t_k, t_{k+1}]``. The reference residual ``r_ref`` is eq. (7) applied to
the plant's mean contact torque over ``[t_{k−1}, t_k]`` (exact ZOH), then the scenario's
residual filter: what ``r`` must equal.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, fields

import numpy as np

from sensorless.core.control import ComputedTorqueController
from sensorless.core.detection import ConstantLevels
from sensorless.core.events import ContactEvent
from sensorless.core.filters import LowPass
from sensorless.core.model import FloatArray, RobotModel
from sensorless.core.monitor import CollisionMonitor, CollisionRecord, MonitorRecord, TaskController
from sensorless.core.planar2r import Planar2R
from sensorless.core.supervisor import Supervisor
from sensorless.core.trajectory import StraightPath
from sensorless.sim.obstacles import CircleObstacle
from sensorless.sim.plant import (
    Planar2RPlant,
    Plant,
    PlantTruth,
    SimulationDiverged,
    closed_loop,
)
from sensorless.sim.scenario import Scenario
from sensorless.sim.sensors import DifferentiatedVelocity, Encoder, JointSensors

LINK_RADIUS_2R = 0.005  # m, collision cylinders of robots/planar_2r.urdf


def build_model(scenario: Scenario) -> RobotModel:
    """The observer's and controller's model of the scenario's robot."""
    return scenario.robot.build_model()


def build_plant(scenario: Scenario) -> Plant:
    """The scenario's plant at ``simulation.q0``, ``qd0``."""
    sim = scenario.simulation
    q0 = np.array(sim.q0)
    qd0 = np.array(sim.qd0) if sim.qd0 else np.zeros(scenario.n)
    if scenario.plant.kind == "rk4":
        circles = tuple(o for o in scenario.obstacles if isinstance(o, CircleObstacle))
        return Planar2RPlant(
            Planar2R(scenario.robot.planar2r), circles, q0, qd0, scenario.plant.step
        )
    from sensorless.sim.mujoco_plant import MujocoPlant

    rob, plant = scenario.robot, scenario.plant
    planar = rob.analytic
    mounted = [
        o.as_sphere(LINK_RADIUS_2R) if isinstance(o, CircleObstacle) else o
        for o in scenario.obstacles
    ]
    gravity = (0.0, 0.0, -rob.planar2r.g0) if planar else rob.gravity
    if planar:
        from sensorless.robots import PLANAR_2R_URDF

        urdf = PLANAR_2R_URDF  # the analytic arm's URDF twin (agrees to 1e-10)
    else:
        assert rob.path is not None  # a URDF robot's spec holds its resolved path
        urdf = rob.path
    return MujocoPlant(
        urdf,
        mounted,
        q0,
        qd0,
        timestep=plant.step,
        gravity=gravity,
        locked_joints=None if planar else rob.locked_joints,
        armature=rob.armature,
        friction=[f for f in (rob.friction, plant.friction) if f is not None],
        payloads=[*rob.payloads, *([plant.payload] if plant.payload else [])],
    )


def effort_limits(scenario: Scenario, model: RobotModel) -> FloatArray:
    """Per-joint effort limits ``(n,)`` [N·m] the drives saturate at: the URDF's (``inf``
    where it gives none, and for the analytic 2R); all ``inf`` with
    ``robot.effort_limits = false``."""
    lim = getattr(model, "effort_limit", None)
    if lim is None or not scenario.robot.effort_limits:
        return np.full(model.n, np.inf)
    return np.asarray(lim, dtype=float)


def build_sensors(scenario: Scenario, rng: np.random.Generator) -> JointSensors:
    """Encoders (seeded grid offsets) and the velocity estimate of ``[sensors]``."""
    sen, Ts = scenario.sensors, scenario.simulation.control_period
    encoder = None
    if sen.counts_per_turn:
        res = np.array(sen.resolution)
        encoder = (
            Encoder.with_random_offset(res, rng)
            if sen.random_offsets
            else Encoder(res, np.zeros(res.size))
        )
    velocity = (
        DifferentiatedVelocity(Ts, sen.velocity_filter)
        if sen.velocity == "differentiated"
        else None
    )
    return JointSensors(encoder, velocity)


def build_monitor(scenario: Scenario, model: RobotModel) -> CollisionMonitor:
    """The core loop the scenario asks for: observer, thresholds, supervisor, controller."""
    n, Ts = model.n, scenario.simulation.control_period
    det, fm = scenario.detection, scenario.free_motion
    path = StraightPath(
        np.array(scenario.simulation.q0),
        np.array(scenario.motion.q_goal),
        scenario.motion.t_start,
        scenario.motion.move_time,
    )
    ct = ComputedTorqueController(model, np.array(fm.Kp), np.array(fm.Kd), path.q_goal)
    limits = effort_limits(scenario, model)
    controller = TaskController(
        model, ct, path, Ts, fm.on_collision, fm.reaction.stop_time, scenario.hybrid,
        limits=None if np.all(np.isinf(limits)) else limits, settings=fm.reaction,
    )  # fmt: skip
    supervisor = Supervisor(scenario.supervisor, n, Ts) if scenario.supervisor is not None else None
    return CollisionMonitor(
        model,
        np.array(scenario.observer.K),
        det.behaviour(n) or ConstantLevels(np.array(det.thresholds), n, det.collision_factor),
        Ts,
        residual_filter=scenario.observer.residual_filter,
        arming_delay=det.arming_delay,
        supervisor=supervisor,
        controller=controller,
    )


def log_columns(log: RunLog) -> dict[str, np.ndarray]:
    """A log's arrays as flat columns: ``name`` for (N,), ``name_1 … name_m`` (1-based
    joint/axis index) for (N, m)."""
    out: dict[str, np.ndarray] = {}
    for f in fields(log):
        arr = getattr(log, f.name)
        if arr.ndim == 1:
            out[f.name] = arr
        else:
            for j in range(arr.shape[1]):
                out[f"{f.name}_{j + 1}"] = arr[:, j]
    return out


@dataclass(frozen=True)
class RunLog:
    """Every signal of a run, ``N`` control samples on axis 0, ``n`` joints.

    Attributes
    ----------
    t : (N,) [s];  q, qd : (N, n) — true state [rad], [rad/s]
    q_meas, qd_meas : (N, n) — sensor reading [rad] and velocity estimate [rad/s]
    q_ref : (N, n) — free-motion reference [rad] (nan in hybrid)
    tau : (N, n) — torque applied over ``[t_k, t_{k+1}]`` [N·m]: the command saturated at the
        URDF effort limits, what the drives deliver and the observer is given
    tau_cmd : (N, n) — the controller's command before saturation [N·m]
    saturated : (N,) int — 1 where some joint's command exceeded its effort limit
    tau_c : (N, n) — plant's mean contact joint torque over ``[t_{k−1}, t_k]`` [N·m]
    r : (N, n) — residual [N·m];  r_ref : (N, n) — eq. (7) applied to ``tau_c`` [N·m]
    level : (N, n) — contact level θ [N·m]
    phase : (N,) int — :class:`~sensorless.core.supervisor.Phase` used for ``τ_k``
    collision : (N,) int — 1 while a collision is latched;  link : (N,) int — its eq. (8) link
    contact_link : (N,) int — highest robot link in contact at ``t_k`` (plant truth, 0 none)
    contact_point : (N, 3) — contact point, world [m] (nan if none)
    contact_force : (N, 3) — total contact force on the robot, world [N]
    f : (N,) — ‖r‖ the controller reads [N·m];  f_d : (N,) — its set point (nan outside hybrid)
    s, s_d : (N,) — tangent velocity component ``s_component`` and its reference [rad/s]
    """

    t: FloatArray
    q: FloatArray
    qd: FloatArray
    q_meas: FloatArray
    qd_meas: FloatArray
    q_ref: FloatArray
    tau: FloatArray
    tau_cmd: FloatArray
    tau_c: FloatArray
    r: FloatArray
    r_ref: FloatArray
    level: FloatArray
    phase: np.ndarray
    collision: np.ndarray
    link: np.ndarray
    contact_link: np.ndarray
    saturated: np.ndarray
    contact_point: FloatArray
    contact_force: FloatArray
    f: FloatArray
    f_d: FloatArray
    s: FloatArray
    s_d: FloatArray

    def columns(self) -> dict[str, np.ndarray]:
        """Flat columns ``name`` or ``name_1 … name_n`` (1-based joint/axis index)."""
        return log_columns(self)


class _Recorder:
    """Preallocated columns of a :class:`RunLog`, filled sample by sample."""

    def __init__(self, N: int, n: int, hybrid_component: int) -> None:
        self.cols: dict[str, np.ndarray] = {
            k: np.zeros((N, n))
            for k in (
                "q",
                "qd",
                "q_meas",
                "qd_meas",
                "q_ref",
                "tau",
                "tau_cmd",
                "tau_c",
                "r",
                "r_ref",
                "level",
            )
        }
        self.cols["contact_point"] = np.full((N, 3), np.nan)
        self.cols["contact_force"] = np.zeros((N, 3))
        self.cols.update({k: np.full(N, np.nan) for k in ("f", "f_d", "s", "s_d")})
        self.cols.update(
            {
                k: np.zeros(N, dtype=np.int64)
                for k in ("phase", "collision", "link", "contact_link", "saturated")
            }
        )
        self.component = hybrid_component

    def record(
        self,
        k: int,
        q: FloatArray,
        qd: FloatArray,
        q_m: FloatArray,
        qd_m: FloatArray,
        rec: MonitorRecord,
        tau: FloatArray,
        r_ref: FloatArray,
        truth: PlantTruth,
        f_d: float,
    ) -> None:
        c = self.cols
        ctl = rec.command()
        c["q"][k], c["qd"][k], c["q_meas"][k], c["qd_meas"][k] = q, qd, q_m, qd_m
        c["q_ref"][k], c["tau"][k], c["r"][k], c["r_ref"][k] = ctl.q_ref, tau, rec.r, r_ref
        c["tau_cmd"][k], c["saturated"][k] = ctl.tau, bool(np.any(tau != ctl.tau))
        c["level"][k], c["tau_c"][k] = rec.level, truth.tau_c
        c["phase"][k], c["collision"][k], c["link"][k] = int(rec.phase), rec.collision, rec.link
        c["contact_link"][k] = truth.link
        c["contact_point"][k], c["contact_force"][k] = truth.point, truth.force
        c["f"][k] = ctl.f
        if ctl.s is not None and ctl.s_d is not None:
            c["s"][k], c["s_d"][k], c["f_d"][k] = (
                ctl.s[self.component],
                ctl.s_d[self.component],
                f_d,
            )


@dataclass(frozen=True)
class RunResult:
    """A run's log, the monitor's collision records and contact events, the seed and the
    wall time of the loop [s]."""

    log: RunLog
    collisions: tuple[CollisionRecord, ...]
    events: tuple[ContactEvent, ...]
    seed: int
    wall_time: float

    @property
    def detection_time(self) -> float | None:
        """First collision latch [s] (None: none)."""
        return self.collisions[0].t_s if self.collisions else None

    @property
    def switch_time(self) -> float | None:
        """First sample in the hybrid phase [s] (None: never)."""
        k = np.flatnonzero(self.log.phase == 2)
        return float(self.log.t[k[0]]) if k.size else None


def divergence_hint(scenario: Scenario, model: RobotModel) -> str:
    """Cause and fix of a diverging plant, as far as the scenario tells."""
    from sensorless.sim.checks import plant_step_problem

    step = plant_step_problem(scenario, model)
    if step:
        return f"Cause: {step}"
    return (
        "No obstacle is too stiff for plant.step; look at the gains (free_motion.Kp, Kd and"
        " [hybrid] against the control period), the effort limits, and try a smaller plant.step"
    )


def run(scenario: Scenario, seed: int | None = None) -> RunResult:
    """Simulate ``scenario``; ``seed`` overrides ``sensors.seed``."""
    seed = scenario.sensors.seed if seed is None else seed
    model = build_model(scenario)
    plant = build_plant(scenario)
    sensors = build_sensors(scenario, np.random.default_rng(seed))
    monitor = build_monitor(scenario, model)
    Ts, N = scenario.simulation.control_period, scenario.simulation.samples
    phi = np.exp(-np.array(scenario.observer.K) * Ts)
    f_d = scenario.hybrid.f_d if scenario.hybrid is not None else math.nan
    log = _Recorder(N, model.n, scenario.hybrid.s_component if scenario.hybrid else 0)
    limit = effort_limits(scenario, model)  # the drives saturate: what the observer sees
    tau, r_ref = np.zeros(model.n), np.zeros(model.n)
    r_ref_lp = LowPass(Ts, scenario.observer.residual_filter)  # the filter the residual has
    r_ref_lp.reset(r_ref)

    def control(k: int, t: float) -> FloatArray:
        nonlocal tau, r_ref
        q, qd = plant.q, plant.qd
        q_m, qd_m = sensors.read(q, qd)
        rec = monitor.step(t, q_m, qd_m, tau)
        if rec.fault is not None:  # the simulated sensors read what no arm can do
            raise SimulationDiverged(
                f"at t = {t:.6f} s the sensors read a fault ({rec.fault}): the simulated arm"
                " left physical values (simulation.q0, qd0?)"
            )
        tau = np.clip(rec.command().tau, -limit, limit)
        truth = plant.truth()
        if k:
            r_ref = phi * r_ref + (1.0 - phi) * truth.tau_c  # eq. (7), exact ZOH
        log.record(k, q, qd, q_m, qd_m, rec, tau, r_ref_lp.update(r_ref), truth, f_d)
        return tau

    wall0 = time.perf_counter()
    try:
        closed_loop(plant, control, N, Ts)
    except SimulationDiverged as exc:  # the plant's, or the sensors' fault: say what to try
        raise SimulationDiverged(f"{exc}. {divergence_hint(scenario, model)}") from exc
    wall = time.perf_counter() - wall0
    monitor.finish()
    cols = log.cols
    return RunResult(
        RunLog(t=np.arange(N, dtype=float) * Ts, **cols),
        tuple(monitor.collisions),
        tuple(monitor.events),
        seed,
        wall,
    )
