"""Closed loop on a URDF arm with MuJoCo as the plant: MuJoCo → sensors → observer →
detector → supervisor → computed torque or n-joint hybrid law → MuJoCo.

Timing is that of :mod:`sensorless.sim.runner`: at ``t_k`` the residual is updated with the
torque applied over ``[t_{k−1}, t_k]``, and the reference residual (eq. 7 applied to the
true contact torque) with MuJoCo's mean contact torque over the same interval.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from sensorless.core.control import ComputedTorqueController, HybridForceMotionController
from sensorless.core.detection import ThresholdDetector
from sensorless.core.filters import LowPass
from sensorless.core.model import FloatArray
from sensorless.core.observer import MomentumObserver
from sensorless.core.pinocchio_model import PinocchioModel
from sensorless.core.supervisor import Phase, Supervisor
from sensorless.sim.arm_scenario import ArmScenario, quintic
from sensorless.sim.mujoco_plant import MujocoPlant
from sensorless.sim.runner import log_columns
from sensorless.sim.sensors import DifferentiatedVelocity, Encoder


@dataclass(frozen=True)
class ArmRunLog:
    """Every signal of an arm run, ``N`` control samples on axis 0, ``n`` joints.

    Attributes
    ----------
    t : (N,) [s];  q, qd : (N, n) true state [rad], [rad/s]
    q_meas, qd_meas : (N, n) — encoder reading [rad] and velocity estimate [rad/s]
    q_ref : (N, n) — trajectory reference [rad]
    tau : (N, n) — torque applied over ``[t_k, t_{k+1}]`` [N·m]
    tau_c : (N, n) — MuJoCo's mean contact joint torque over ``[t_{k−1}, t_k]`` [N·m]
    r : (N, n) — residual [N·m];  r_ref : (N, n) — eq. (7) applied to ``tau_c`` [N·m]
    phase : (N,) int — supervisor phase used for ``τ_k``
    contact_link : (N,) int — highest robot link in contact at ``t_k`` (0 none)
    contact_point : (N, 3) — force-weighted contact point, world [m] (nan if none)
    contact_force : (N, 3) — total contact force on the robot, world [N]
    f, f_d : (N,) — ``‖r‖`` and its set point [N·m] (f_d nan outside hybrid)
    s, s_d : (N,) — tangent velocity component ``s_component`` and its reference [rad/s]
    """

    t: FloatArray
    q: FloatArray
    qd: FloatArray
    q_meas: FloatArray
    qd_meas: FloatArray
    q_ref: FloatArray
    tau: FloatArray
    tau_c: FloatArray
    r: FloatArray
    r_ref: FloatArray
    phase: np.ndarray
    contact_link: np.ndarray
    contact_point: FloatArray
    contact_force: FloatArray
    f: FloatArray
    f_d: FloatArray
    s: FloatArray
    s_d: FloatArray

    def columns(self) -> dict[str, np.ndarray]:
        """Flat columns ``name`` or ``name_1 … name_n`` (1-based joint/axis index)."""
        return log_columns(self)


@dataclass(frozen=True)
class ArmRunResult:
    """Log, events [s] (``None`` if not reached), isolated link and loop wall time [s]."""

    log: ArmRunLog
    detection_time: float | None
    switch_time: float | None
    isolated_link: int
    wall_time: float


def build_model(scenario: ArmScenario) -> PinocchioModel:
    """The observer's Pinocchio model of the scenario's robot (joint counts checked)."""
    rob = scenario.robot
    model = PinocchioModel(scenario.urdf, rob.locked_joints, gravity=rob.gravity)
    scenario.check_joints(model.n)
    return model


def build_plant(scenario: ArmScenario) -> MujocoPlant:
    """The MuJoCo plant of the scenario, at rest at ``simulation.q0``."""
    rob, sim = scenario.robot, scenario.simulation
    return MujocoPlant(
        scenario.urdf,
        scenario.obstacles,
        np.array(sim.q0),
        np.zeros(len(sim.q0)),
        timestep=sim.plant_step,
        gravity=rob.gravity,
        locked_joints=rob.locked_joints,
    )


def run_arm(scenario: ArmScenario, seed: int | None = None) -> ArmRunResult:
    """Simulate ``scenario``; ``seed`` overrides ``sensors.seed``."""
    model = build_model(scenario)
    plant = build_plant(scenario)
    n = model.n
    sim, sen, traj = scenario.simulation, scenario.sensors, scenario.trajectory
    Ts = sim.control_period
    rng = np.random.default_rng(sen.seed if seed is None else seed)
    encoder = (
        Encoder.with_random_offset(np.full(n, 2 * math.pi / sen.counts_per_turn), rng)
        if sen.counts_per_turn > 0
        else None
    )
    velocity = DifferentiatedVelocity(Ts, sen.velocity_filter)
    K = np.array(scenario.observer.K)
    observer = MomentumObserver(model, K)
    phi = np.exp(-K * Ts)
    detector = ThresholdDetector(
        np.array(scenario.detection.thresholds), n, scenario.detection.arming_delay
    )
    supervisor = Supervisor(scenario.supervisor) if scenario.supervisor else None
    ct = ComputedTorqueController(
        model, np.array(scenario.free_motion.Kp), np.array(scenario.free_motion.Kd), sim.q0
    )
    hyb = scenario.hybrid
    hybrid = HybridForceMotionController(model, hyb.gains()) if hyb else None
    r_lp = LowPass(Ts, hyb.residual_filter if hyb else 0.0)
    r_lp.reset(np.zeros(n))
    q0, dq = np.array(sim.q0), np.array(traj.q_goal) - np.array(sim.q0)

    N = round(sim.duration / Ts) + 1
    L = {
        k: np.zeros((N, n))
        for k in ("q", "qd", "q_meas", "qd_meas", "q_ref", "tau", "tau_c", "r", "r_ref")
    }
    L["contact_point"] = np.full((N, 3), np.nan)
    L["contact_force"] = np.zeros((N, 3))
    L1 = {k: np.full(N, np.nan) for k in ("f", "f_d", "s", "s_d")}
    phase_log, link_log = np.zeros(N, dtype=np.int64), np.zeros(N, dtype=np.int64)
    detection_time: float | None = None
    brake: tuple[float, float, float] | None = None  # (t, s, ṡ) at detection, for "stop"
    isolated = 0
    tau = np.zeros(n)
    r, r_ref, r_ctrl = np.zeros(n), np.zeros(n), np.zeros(n)
    s_d_vec = np.zeros(n - 1)
    sd_dot_vec = np.zeros(n - 1)
    wall0 = time.perf_counter()
    for k in range(N):
        t = k * Ts
        q_true, qd_true = plant.q, plant.qd
        q_m = encoder.measure(q_true) if encoder is not None else q_true
        if k == 0:
            velocity.reset(q_m, np.zeros(n))
            qd_m = np.zeros(n)
            observer.reset(t, q_m, qd_m)
            detector.reset(t)
        else:
            if sen.velocity == "exact":
                qd_m = qd_true
            else:
                velocity.update(q_m)
                qd_m = velocity.filtered
            r = observer.update(t, q_m, qd_m, tau)
            r_ref = phi * r_ref + (1.0 - phi) * plant.tau_c_last_step
            r_ctrl = r_lp.update(r)
        detection = detector.update(t, r)
        if detection.collided:
            if detection_time is None:
                detection_time = t
                if scenario.free_motion.on_detection == "stop":
                    s_det, sd_det, _ = quintic(t, traj.t_start, traj.move_time)
                    brake = (t, s_det, sd_det)
            isolated = max(isolated, detection.link)
        if supervisor is not None:
            before = supervisor.phase
            phase = supervisor.update(t, q_m, qd_m, detection)
        else:
            before = phase = Phase.COLLISION if detection_time is not None else Phase.FREE
        if brake is None:
            s_, sd_, sdd_ = quintic(t, traj.t_start, traj.move_time)
        else:  # constant path deceleration to rest in stop_time
            t_b, s_b, sd_b = brake
            T_stop = scenario.free_motion.stop_time
            u = min(t - t_b, T_stop)
            s_ = s_b + sd_b * (u - 0.5 * u * u / T_stop)
            sd_ = sd_b * (1.0 - u / T_stop)
            sdd_ = -sd_b / T_stop if t - t_b < T_stop else 0.0
        q_ref, qd_ref, qdd_ref = q0 + s_ * dq, sd_ * dq, sdd_ * dq
        if phase is Phase.HYBRID and hybrid is not None and hyb is not None:
            if before is not Phase.HYBRID:
                hybrid.reset(r_ctrl)
            t_rel = t - (supervisor.switch_time or 0.0) if supervisor else 0.0
            w = 2.0 * math.pi * hyb.s_frequency
            s_d_vec[hyb.s_component] = hyb.s_amplitude * math.sin(w * t_rel)
            sd_dot_vec[hyb.s_component] = hyb.s_amplitude * w * math.cos(w * t_rel)
            cmd = hybrid.update(
                0.0 if before is not Phase.HYBRID else Ts,
                q_m,
                qd_m,
                r_ctrl,
                s_d_vec,
                sd_dot_vec,
                hyb.f_d,
            )
            tau = cmd.tau
            L1["f_d"][k] = hyb.f_d
            L1["s"][k], L1["s_d"][k] = cmd.s[hyb.s_component], s_d_vec[hyb.s_component]
        else:
            tau = ct.update(q_m, qd_m, (q_ref, qd_ref, qdd_ref))
        L1["f"][k] = float(np.linalg.norm(r_ctrl if phase is Phase.HYBRID else r))
        contacts = plant.contacts()
        if contacts:
            forces = np.array([c.force for c in contacts])
            weights = np.linalg.norm(forces, axis=1)
            points = np.array([c.point for c in contacts])
            L["contact_force"][k] = forces.sum(axis=0)
            if weights.sum() > 0:
                L["contact_point"][k] = weights @ points / weights.sum()
            link_log[k] = max(c.link for c in contacts)
        L["q"][k], L["qd"][k], L["q_meas"][k], L["qd_meas"][k] = q_true, qd_true, q_m, qd_m
        L["q_ref"][k], L["tau"][k], L["r"][k], L["r_ref"][k] = q_ref, tau, r, r_ref
        L["tau_c"][k] = plant.tau_c_last_step if k else 0.0
        phase_log[k] = int(phase)
        if k < N - 1:
            plant.step(tau, Ts, sim.substeps)
    wall = time.perf_counter() - wall0
    log = ArmRunLog(t=np.arange(N) * Ts, phase=phase_log, contact_link=link_log, **L, **L1)
    return ArmRunResult(
        log,
        detection_time,
        supervisor.switch_time if supervisor else None,
        isolated,
        wall,
    )
