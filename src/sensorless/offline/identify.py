"""``sensorless identify``: a robot's dynamics identified from its own free-motion logs.

Each log is read as ``analyze`` reads it (the robot file's ``[log]`` layout, currents times
its drive gains), its faulty samples left out. ``q``, ``q̇`` and ``τ`` go through the same
zero-phase low-pass (a 4th-order Butterworth run forwards and backwards: no lag between the
torque and the motion it explains), ``q̈`` is the time derivative of the filtered ``q̇``, and
the filter's first and last :data:`EDGE` seconds are dropped. The samples of every
``LOGS`` file are fit together (:func:`sensorless.core.model_id.identify`); each
``--holdout`` log is then predicted by the identified model and by the robot file's own.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.signal import butter, filtfilt

from sensorless.config import ConfigError
from sensorless.core.model import FloatArray
from sensorless.core.model_id import Identified, identify
from sensorless.core.pinocchio_model import PinocchioModel
from sensorless.offline.jointlog import LogError
from sensorless.offline.logfile import LogFormat
from sensorless.offline.robot import RobotFile
from sensorless.offline.signals import check_log

CUTOFF_HZ = 4.0  # Hz, the low-pass of q, q̇, τ: above the trajectories' harmonics, below noise
EDGE = 0.5  # s dropped at both ends of a filtered log
MAX_SAMPLES = 20_000  # samples fit at most (every k-th of each log beyond): 0.3 s per 10 k


@dataclass(frozen=True)
class Samples:
    """One log's filtered samples: ``t`` (N,) [s], ``q``, ``qd``, ``qdd``, ``tau`` (N, n)
    [rad, rad/s, rad/s², N·m], and the file."""

    path: Path
    t: FloatArray
    q: FloatArray
    qd: FloatArray
    qdd: FloatArray
    tau: FloatArray


def samples(cfg: RobotFile, model: PinocchioModel, path: str | Path, cutoff: float) -> Samples:
    """A log's samples for identification (module docstring)."""
    checked = check_log(cfg, model, path)
    log, ok = checked.log, checked.ok
    step = float(np.median(np.diff(log.t)))
    nyquist = 0.5 / step
    if not 0 < cutoff < nyquist:
        raise ConfigError(
            f"--cutoff must be in (0, {nyquist:g}) Hz for {log.path.name}, got {cutoff}"
        )
    pad = round(EDGE / step)
    if len(log.t) <= 2 * pad + 20:
        raise LogError(f"{log.path.name}: {len(log.t)} samples; identification needs more than"
                       f" {2 * pad + 20} ({EDGE} s of filter edge at each end)")  # fmt: skip
    b, a = butter(4, cutoff / nyquist)
    q, qd, tau = (filtfilt(b, a, x, axis=0) for x in (log.q, log.qd, checked.tau))
    qdd = np.gradient(qd, log.t, axis=0)
    keep = np.zeros(len(log.t), dtype=bool)
    keep[pad : len(log.t) - pad] = True
    keep &= ok
    return Samples(log.path, log.t[keep], q[keep], qd[keep], qdd[keep], tau[keep])


def input_torque(model: PinocchioModel, s: Samples) -> FloatArray:
    """What the robot file's own model predicts for ``s`` (N, n) [N·m]: ``M q̈ + C q̇ + g``
    and its friction."""
    tau = np.array([model.M(q) @ a + model.nle(q, v) for q, v, a in zip(s.q, s.qd, s.qdd,
                                                                       strict=True)])  # fmt: skip
    if model.friction is not None:
        g = np.array([model.g(q) for q in s.q]) if model.friction.load_dependent else None
        tau += model.friction.torque(s.qd, g)
    return tau


def rms(err: FloatArray) -> list[float]:
    """Per-joint RMS of ``err`` (N, n) [N·m], to 1e-4."""
    return [round(float(v), 4) for v in np.sqrt(np.mean(err**2, axis=0))]


@dataclass(frozen=True)
class Prediction:
    """A held-out log's measured torque and what each model predicts, ``(N, n)`` [N·m]."""

    samples: Samples
    identified: FloatArray
    input_model: FloatArray


def identify_logs(
    cfg: RobotFile,
    logs: list[str],
    holdout: list[str],
    cutoff: float = CUTOFF_HZ,
) -> tuple[Identified, dict[str, Any], list[Prediction]]:
    """Identify from ``logs``, score on ``holdout``: the estimate, the summary and the
    held-out predictions."""
    if cfg.spec.payloads:
        raise ConfigError(
            "payloads: identify the arm from logs without a payload (its [[payloads]] would be"
            " counted twice: in the logs' torques and in the file written)"
        )
    model = cfg.build_model(identified=False)  # the URDF's bodies: the start of the fit
    fit = [samples(cfg, model, p, cutoff) for p in logs]
    total = sum(len(s.q) for s in fit)
    stride = max(1, -(-total // MAX_SAMPLES))
    stack = {
        k: np.vstack([getattr(s, k)[::stride] for s in fit]) for k in ("q", "qd", "qdd", "tau")
    }
    v_s = cfg.spec.friction.smooth_velocity if cfg.spec.friction else 0.01
    try:
        est = identify(model, stack["q"], stack["qd"], stack["qdd"], stack["tau"], v_s)
    except ValueError as exc:
        raise LogError(f"identify: {exc}") from None
    reference = cfg.build_model()
    summary: dict[str, Any] = {
        "logs": [Path(p).name for p in logs],
        "samples": len(stack["q"]),
        "cutoff_hz": cutoff,
        "condition": round(est.condition, 1),
        "prior": est.prior,
        "unexcited": list(est.unexcited),
        "rms_nm_fit": [round(float(v), 4) for v in est.rms_nm],
        "holdout": [],
    }
    predictions = []
    for p in holdout:
        s = samples(cfg, model, p, cutoff)
        pred = Prediction(s, est.predict(model, s.q, s.qd, s.qdd), input_torque(reference, s))
        predictions.append(pred)
        summary["holdout"].append({
            "file": s.path.name,
            "rms_nm": rms(pred.identified - s.tau),
            "rms_nm_input_model": rms(pred.input_model - s.tau),
        })  # fmt: skip
    return est, summary, predictions


def _toml(value: Any) -> str:
    return json.dumps(value)  # numbers, strings, booleans and their arrays read as TOML


def _vec(values: FloatArray | Sequence[float]) -> str:
    return "[" + ", ".join(f"{float(v):.10g}" for v in values) + "]"


def robot_text(
    cfg: RobotFile, model: PinocchioModel, est: Identified, out_dir: Path, note: str
) -> str:
    """The robot file of the identified model, its URDF path relative to ``out_dir``."""
    spec = cfg.spec
    urdf = Path(os.path.relpath(cfg.urdf, out_dir.resolve())).as_posix()
    lines = [f"# sensorless identify: {note}", f"name = {_toml(cfg.name + '_identified')}", "",
             "[robot]", f"urdf = {_toml(urdf)}", f"gravity = {_vec(spec.gravity)}"]  # fmt: skip
    if spec.locked_joints:
        lines.append("locked_joints = { " + ", ".join(
            f"{k} = {float(v)!r}" for k, v in spec.locked_joints.items()) + " }")  # fmt: skip
    if spec.drive_gains:
        lines.append(f"drive_gains = {_vec(spec.drive_gains)}   # N·m/A, the input file's")
    lines += [f"armature = {_vec(est.armature)}   # kg·m², identified", "",
              "[friction]   # identified", f"viscous = {_vec(est.viscous)}   # N·m·s/rad",
              f"coulomb = {_vec(est.coulomb)}   # N·m", f"offset = {_vec(est.offset)}   # N·m",
              f"smooth_velocity = {spec.friction.smooth_velocity if spec.friction else 0.01}",
              ""]  # fmt: skip
    if cfg.observer.K:
        lines += ["[observer]", f"K = {_vec(cfg.observer.K)}", ""]
    log = {f.name: getattr(cfg.log, f.name) for f in dataclasses.fields(LogFormat)
           if getattr(cfg.log, f.name) != f.default}  # fmt: skip
    lines += ["[log]", *(f"{k} = {_toml(list(v) if isinstance(v, tuple) else v)}"
                         for k, v in log.items()), ""]  # fmt: skip
    for name, pi in zip(model.joint_names, est.standard, strict=True):
        m, mx, my, mz, ixx, ixy, iyy, ixz, iyz, izz = pi  # Pinocchio's order → the file's
        standard = _vec([ixx, ixy, ixz, iyy, iyz, izz, mx, my, mz, m])
        lines += ["[[links]]   # [I_xx, I_xy, I_xz, I_yy, I_yz, I_zz, m c_x, m c_y, m c_z, m]",
                  f"joint = {_toml(name)}", f"standard = {standard}", ""]  # fmt: skip
    return "\n".join(lines)
