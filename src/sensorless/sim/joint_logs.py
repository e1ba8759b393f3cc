"""Joint logs of a simulated robot, written as a real robot's log (CSV: time, q, q̇, τ).

What the offline tools must survive is a robot whose friction the model does not know: here
the plant (MuJoCo, any URDF) carries a friction that grows with the gravity load the joint
transmits and rises at velocity reversals, ``τ_f = F_v q̇ + (F_c + F_l |g(q)| + F_s
exp(−(q̇/v_st)²)) sign(q̇) + τ_0`` (``true_friction``, realized by
:class:`~sensorless.sim.mujoco_plant.MujocoPlant`), rotor inertias and a payload the URDF
does not have, and the log records the torque the drives apply, as a real arm reports it.
Contacts are injected as external joint torques over stated intervals (``pulses``), so the
log comes with its labels.

The motion is a sum of sines per joint about a pose, tracked by computed torque on the
rigid-body model; ``center`` and the amplitudes choose the region of the state space (and
so the gravity load) a log covers — a *motion type*.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sensorless.core.model import FloatArray
from sensorless.core.pinocchio_model import JointFriction, PinocchioModel
from sensorless.core.robot import Payload
from sensorless.sim.mujoco_plant import MujocoPlant
from sensorless.sim.obstacles import SphereObstacle
from sensorless.sim.plant import closed_loop


@dataclass(frozen=True)
class Pulse:
    """An injected contact: external joint torque ``torque`` (n,) [N·m] from ``start_s`` to
    ``end_s`` [s] (ramped over 20 ms at both ends, as a hand pushes)."""

    start_s: float
    end_s: float
    torque: tuple[float, ...]


@dataclass(frozen=True)
class Motion:
    """Sum of sines about ``center`` (n,) [rad]: joint i moves by ``amplitude[i] ×
    sin(2π frequency[i] t)`` [rad], frequencies [Hz]; starts and ends at rest through a
    0.5-s ramp of the amplitude."""

    center: tuple[float, ...]
    amplitude: tuple[float, ...]
    frequency: tuple[float, ...]

    def sample(self, t: float, duration: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``q_d``, ``q̇_d``, ``q̈_d`` (n,) at ``t`` [s]."""
        c, a, f = (
            np.asarray(v, dtype=float) for v in (self.center, self.amplitude, self.frequency)
        )
        w = 2 * np.pi * f
        ramp, ramp_d = _ramp(t, duration)
        s, co = np.sin(w * t), np.cos(w * t)
        q = c + ramp * a * s
        qd = ramp * a * w * co + ramp_d * a * s
        qdd = -ramp * a * w * w * s + 2 * ramp_d * a * w * co
        return q, qd, qdd


def _ramp(t: float, duration: float, rise: float = 0.5) -> tuple[float, float]:
    """A smooth 0 → 1 → 0 envelope and its derivative (cosine ramps of ``rise`` s)."""
    if t < rise:
        x = t / rise
        return 0.5 - 0.5 * np.cos(np.pi * x), 0.5 * np.pi / rise * np.sin(np.pi * x)
    if t > duration - rise:
        x = max(0.0, (duration - t) / rise)
        return 0.5 - 0.5 * np.cos(np.pi * x), -0.5 * np.pi / rise * np.sin(np.pi * x)
    return 1.0, 0.0


def _pulse_torque(pulses: Sequence[Pulse], t: float, n: int, rise: float = 0.02) -> FloatArray:
    tau = np.zeros(n)
    for p in pulses:
        if p.start_s <= t <= p.end_s:
            k = min(1.0, (t - p.start_s) / rise, (p.end_s - t) / rise)
            tau += k * np.asarray(p.torque, dtype=float)
    return tau


def simulate_log(
    urdf: str | Path,
    locked_joints: dict[str, float],
    motion: Motion,
    duration: float,
    true_friction: JointFriction,
    pulses: Sequence[Pulse] = (),
    period: float = 1e-3,
    gains: tuple[float, float] = (400.0, 40.0),
    armature: Sequence[float] = (),
    payloads: Sequence[Payload] = (),
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Simulate and return ``t`` (N,) [s], ``q``, ``q̇`` (N, n) [rad, rad/s] as measured
    (exact), and ``τ`` (N, n) [N·m] the torque the drives applied from each sample to the
    next (the log's torque). The plant has ``true_friction`` (:class:`MujocoPlant` realizes
    it), rotor inertias ``armature`` (n,) [kg·m²] and ``payloads``, which the tracking
    controller's model (the URDF's) does not know, and feels the pulses' ``τ_ext`` besides
    ``τ``."""
    model = PinocchioModel(urdf, locked_joints)
    n = model.n
    q0, _, _ = motion.sample(0.0, duration)
    far = SphereObstacle((50.0, 50.0, 50.0), 0.01, 1000.0, 0.0, 0.1)  # nothing to touch
    plant = MujocoPlant(urdf, [far], q0, np.zeros(n), timestep=period,
                        locked_joints=locked_joints, friction=[true_friction],
                        armature=armature, payloads=payloads)  # fmt: skip
    kp, kd = gains
    N = round(duration / period) + 1
    t = np.arange(N, dtype=np.float64) * period
    q, qd, tau = np.empty((N, n)), np.empty((N, n)), np.empty((N, n))

    def computed_torque(k: int, t_k: float) -> FloatArray:
        q[k], qd[k] = plant.q, plant.qd
        q_d, qd_d, qdd_d = motion.sample(t_k, duration)
        acc = qdd_d + kp * (q_d - q[k]) + kd * (qd_d - qd[k])
        tau[k] = model.M(q[k]) @ acc + model.nle(q[k], qd[k])
        return tau[k]

    closed_loop(plant, computed_torque, N, period, lambda t_k: _pulse_torque(pulses, t_k, n))
    return t, q, qd, tau


def write_log(path: Path, t: FloatArray, q: FloatArray, qd: FloatArray, tau: FloatArray) -> None:
    """CSV without a header, one row per sample: ``t, q_1…q_n, q̇_1…q̇_n, τ_1…τ_n`` (the
    ``[log]`` columns ``time = 1``, ``q = [2…n+1]``, ``qd``, ``torque`` after them)."""
    data = np.column_stack([t, q, qd, tau])
    np.savetxt(path, data, delimiter=",", fmt="%.9g")
