"""Closed loop of the paper's experiment: plant → sensors → observer → detector → supervisor
→ controller → plant, one control period at a time.

At sample ``k`` (time ``t_k = k T_s``) the loop reads the encoders, differentiates, updates
the residual with the torque applied over ``[t_{k−1}, t_k]``, classifies, switches phase and
computes ``τ_k``, which the plant then holds over ``[t_k, t_{k+1}]``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields

import numpy as np

from sensorless.core.control import ComputedTorqueController, HybridForceMotionController
from sensorless.core.detection import ThresholdDetector
from sensorless.core.filters import LowPass
from sensorless.core.model import FloatArray
from sensorless.core.observer import MomentumObserver
from sensorless.core.planar2r import Planar2R, Planar2RParams
from sensorless.core.supervisor import Phase, Supervisor
from sensorless.sim.mujoco_2r import Mujoco2RPlant
from sensorless.sim.plant import Planar2RPlant
from sensorless.sim.scenario import Scenario
from sensorless.sim.sensors import DifferentiatedVelocity, Encoder


def log_columns(log: object) -> dict[str, np.ndarray]:
    """A log dataclass's arrays as flat columns: ``name`` for (N,), ``name_1 … name_m``
    (1-based joint/axis index) for (N, m)."""
    out: dict[str, np.ndarray] = {}
    for f in fields(log):  # type: ignore[arg-type]
        arr = getattr(log, f.name)
        if arr.ndim == 1:
            out[f.name] = arr
        else:
            for j in range(arr.shape[1]):
                out[f"{f.name}_{j + 1}"] = arr[:, j]
    return out


@dataclass(frozen=True)
class RunLog:
    """Every signal of a run, time on axis 0 (``N`` control samples).

    Attributes
    ----------
    t : (N,) — sample time [s]
    q, qd : (N, 2) — true joint position [rad] and velocity [rad/s]
    q_meas, qd_meas : (N, 2) — encoder reading [rad] and differentiated velocity [rad/s]
    tau : (N, 2) — commanded torque applied over ``[t_k, t_{k+1}]`` [N·m]
    tau_c : (N, 2) — true contact joint torque at ``t_k`` [N·m]
    r : (N, 2) — residual [N·m]
    phase : (N,) int — :class:`~sensorless.core.supervisor.Phase` used for ``τ_k``
    f : (N,) — ``‖r‖`` [N·m];  f_d : (N,) — force set point [N·m] (nan outside hybrid)
    s, s_d : (N,) — ``Tᵀ q̇_meas`` and its reference [rad/s] (nan outside hybrid)
    contact_link : (N,) int — link in contact (0 none);  contact_d : (N,) — distance [m]
    contact_point : (N, 2) — contact point in the base frame [m] (nan if none)
    normal_force : (N,) — Cartesian normal force [N];  penetration : (N,) [m]
    contact_angle : (N,) — polar angle of the contact point on the obstacle [rad] (nan)
    """

    t: FloatArray
    q: FloatArray
    qd: FloatArray
    q_meas: FloatArray
    qd_meas: FloatArray
    tau: FloatArray
    tau_c: FloatArray
    r: FloatArray
    phase: np.ndarray
    f: FloatArray
    f_d: FloatArray
    s: FloatArray
    s_d: FloatArray
    contact_link: np.ndarray
    contact_d: FloatArray
    contact_point: FloatArray
    normal_force: FloatArray
    penetration: FloatArray
    contact_angle: FloatArray

    def columns(self) -> dict[str, np.ndarray]:
        """Flat columns ``name`` or ``name_1, name_2`` (1-based joint/axis index)."""
        return log_columns(self)


@dataclass(frozen=True)
class RunResult:
    """A run's log and the supervisor's event times [s] (``None`` if not reached)."""

    log: RunLog
    detection_time: float | None
    switch_time: float | None
    isolated_link: int


def run(scenario: Scenario, seed: int | None = None) -> RunResult:
    """Simulate ``scenario``; ``seed`` overrides ``scenario.sensors.seed``."""
    sim, sen = scenario.simulation, scenario.sensors
    rng = np.random.default_rng(sen.seed if seed is None else seed)
    model = Planar2R(scenario.robot)
    plant: Planar2RPlant | Mujoco2RPlant
    if sim.plant == "mujoco":
        if dataclasses.replace(scenario.robot, g0=Planar2RParams().g0) != Planar2RParams():
            raise ValueError(
                "simulation.plant = 'mujoco' simulates robots/planar_2r.urdf: [robot] must keep"
                " the paper's parameters (only g0 may change)"
            )
        plant = Mujoco2RPlant(
            scenario.obstacles,
            np.array(sim.q0),
            np.array(sim.qd0),
            sim.plant_step,
            scenario.robot.g0,
            sim.obstacle_mass,
        )
    else:
        plant = Planar2RPlant(model, scenario.obstacles, np.array(sim.q0), np.array(sim.qd0))
    res = np.array(sen.resolution)
    encoder = (
        Encoder.with_random_offset(res, rng) if sen.random_offsets else Encoder(res, np.zeros(2))
    )
    Ts = sim.control_period
    velocity = DifferentiatedVelocity(Ts, sen.velocity_filter)
    observer = MomentumObserver(model, np.array(scenario.observer.K))
    residual_lp = LowPass(Ts, scenario.observer.residual_filter)
    raw_velocity_to_observer = scenario.observer.velocity == "raw"
    detector = ThresholdDetector(
        np.array(scenario.detection.thresholds), 2, scenario.detection.arming_delay
    )
    supervisor = Supervisor(scenario.supervisor)
    ct = ComputedTorqueController(
        model,
        np.array(scenario.free_motion.Kp),
        np.array(scenario.free_motion.Kd),
        np.array(scenario.free_motion.q_d),
    )
    hyb_cfg = scenario.hybrid
    hybrid = HybridForceMotionController(model, hyb_cfg.gains())
    omega = 2.0 * math.pi * hyb_cfg.s_frequency

    N = round(sim.duration / Ts) + 1
    L = {name: np.zeros((N, 2)) for name in ("q", "qd", "q_meas", "qd_meas", "tau", "tau_c", "r")}
    L["contact_point"] = np.full((N, 2), np.nan)
    L1 = {name: np.full(N, np.nan) for name in ("f", "f_d", "s", "s_d", "contact_angle")}
    L1.update({name: np.zeros(N) for name in ("contact_d", "normal_force", "penetration")})
    phase_log = np.zeros(N, dtype=np.int64)
    link_log = np.zeros(N, dtype=np.int64)

    tau = np.zeros(2)
    t = 0.0
    for k in range(N):
        t = k * Ts
        q_m = encoder.measure(plant.q)
        if k == 0:
            velocity.reset(q_m, np.zeros(2))
            qd_m = np.zeros(2)
            observer.reset(t, q_m, qd_m)
            residual_lp.reset(np.zeros(2))
            detector.reset(t)
            r = np.zeros(2)
        else:
            qd_raw = velocity.update(q_m)
            qd_m = velocity.filtered
            r_obs = observer.update(t, q_m, qd_raw if raw_velocity_to_observer else qd_m, tau)
            r = residual_lp.update(r_obs)
        detection = detector.update(t, r)
        before = supervisor.phase
        phase = supervisor.update(t, q_m, qd_m, detection)
        if phase is Phase.HYBRID:
            if before is not Phase.HYBRID:
                hybrid.reset(r)
                dt_int = 0.0
            else:
                dt_int = Ts
            t_rel = t - (supervisor.switch_time or 0.0)
            s_d = hyb_cfg.s_amplitude * math.sin(omega * t_rel)
            sd_dot = hyb_cfg.s_amplitude * omega * math.cos(omega * t_rel)
            cmd = hybrid.update(
                dt_int, q_m, qd_m, r, np.array([s_d]), np.array([sd_dot]), hyb_cfg.f_d
            )
            tau = cmd.tau
            L1["f"][k], L1["f_d"][k], L1["s"][k], L1["s_d"][k] = cmd.f, hyb_cfg.f_d, cmd.s[0], s_d
        else:
            tau = ct.update(q_m, qd_m)
            L1["f"][k] = float(np.hypot(r[0], r[1]))

        contact = plant.contact()
        L["q"][k], L["qd"][k], L["q_meas"][k], L["qd_meas"][k] = plant.q, plant.qd, q_m, qd_m
        L["tau"][k], L["tau_c"][k], L["r"][k] = tau, contact.tau_c, r
        L["contact_point"][k] = contact.point
        phase_log[k], link_log[k] = int(phase), contact.link
        L1["contact_d"][k] = contact.d if contact.link else np.nan
        L1["normal_force"][k] = contact.normal_force
        L1["penetration"][k] = contact.penetration
        L1["contact_angle"][k] = contact.angle
        if k < N - 1:
            plant.step(tau, Ts, sim.substeps)

    log = RunLog(
        t=np.arange(N) * Ts,
        phase=phase_log,
        contact_link=link_log,
        **L,
        **L1,
    )
    return RunResult(
        log, supervisor.detection_time, supervisor.switch_time, supervisor.isolated_link
    )
