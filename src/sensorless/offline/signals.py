"""A log as the analysis takes it: read and checked once (:func:`check_log`, shared by
``analyze``, ``monitor`` and a live replay), its residual over it (:func:`signals`), its
sensor faults and time gaps."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sensorless.config import ConfigError
from sensorless.core.batch import ResidualOverflow, residual_batch
from sensorless.core.faults import MIN_STEP, SensorLimits, log_faults
from sensorless.core.model import FloatArray
from sensorless.core.observer import MAX_K_STEP
from sensorless.core.pinocchio_model import PinocchioModel
from sensorless.core.thresholds import StateThresholds
from sensorless.offline.jointlog import JointLog, LogError
from sensorless.offline.logfile import read_log
from sensorless.offline.robot import RobotFile


@dataclass(frozen=True)
class Signals:
    """What the analysis needs from one log: ``t`` (N,) [s]; ``qd``, ``qdd``, ``tau`` and
    residual ``r``, each (N, n) [rad/s, rad/s², N·m, N·m]; ``K`` (n,) [1/s] the observer gains
    used (the robot's, or the rule of its log's rate); ``load`` (N, n) [N·m] the gravity
    torque ``g(q)`` (the threshold's load term); ``faults``: the sensor faults,
    ``[(row, what is wrong)]`` with ``row`` the 1-based line of the file. A faulty sample is
    not integrated: its ``r`` is nan, its ``qd`` and ``tau`` are those of the previous valid
    sample (the thresholds must not hold its values either)."""

    log: JointLog
    t: FloatArray
    qd: FloatArray
    qdd: FloatArray
    tau: FloatArray
    r: FloatArray
    K: FloatArray
    load: FloatArray
    faults: tuple[tuple[int, str], ...] = ()
    ok: np.ndarray | None = None
    """(N,) bool: the samples that are not faults (None: all)."""
    label: str = ""
    """What to call this stretch of samples (empty: the log's file name)."""

    @property
    def name(self) -> str:
        """The log's file name, or the label of a part of it."""
        return self.label or self.log.path.name

    def levels(self, th: StateThresholds) -> FloatArray:
        """The lower level ``(N, n)`` [N·m] of ``th`` over this log as the live monitor
        has it: computed over the valid samples only (their q̈ over the real step, the peak
        hold counting valid samples), each faulty sample given its predecessor's."""
        if self.ok is None:
            return th.levels(self.qd, self.qdd, self.load)
        ok = self.ok  # qd, qdd, load of the valid samples are theirs (see signals)
        level = np.empty_like(self.qd)
        level[ok] = th.levels(self.qd[ok], self.qdd[ok], self.load[ok])
        return level[last_valid(ok)]


def last_valid(ok: np.ndarray) -> np.ndarray:
    """For each sample, the index of the last valid one at or before it (the first valid one
    for faults before it): how faulty samples hold their predecessor's values. ``ok`` (N,)."""
    first = int(np.argmax(ok))
    held = np.maximum.accumulate(np.where(ok, np.arange(len(ok)), first))
    return held


def sensor_limits(model: PinocchioModel) -> SensorLimits:
    """Bounds of a possible sample: the URDF's limits, widened (:mod:`sensorless.core.faults`)."""
    return SensorLimits.from_urdf_limits(
        model.position_limits, model.velocity_limit, model.effort_limit
    )


@dataclass(frozen=True)
class CheckedLog:
    """A log as every command takes it — ``analyze``, ``monitor`` and a live replay share
    this one check —: ``log`` read with the robot's format; ``tau`` (N, n) [N·m] its joint
    torque; ``K`` (n,) [1/s] the observer gains of its rate; ``faults`` ``[(index, what)]``
    its sensor faults (0-based sample index); ``ok`` (N,) bool the valid samples; ``step``
    [s] its median time step."""

    log: JointLog
    tau: FloatArray
    K: FloatArray
    faults: list[tuple[int, str]]
    ok: np.ndarray
    step: float


def check_log(cfg: RobotFile, model: PinocchioModel, path: str | Path) -> CheckedLog:
    """Read ``path`` and refuse what no command could use right: joints other than the
    model's, mostly faults (:func:`checked_faults`), units that disagree
    (:func:`check_units`: a time in ms gives q̇ 1000 × Δq/Δt), gains with ``K·T_s`` over
    :data:`MAX_K_STEP`. ``LogError`` / ``ConfigError`` naming the file and the key."""
    log = read_log(path, cfg.log, model.joint_names)
    n = model.n
    if log.q.shape[1] != n:
        raise ConfigError(f"log.q has {log.q.shape[1]} columns, the model {n} joints")
    tau = cfg.spec.torque_from(log.effort) if log.effort_is_current else log.effort
    K = cfg.gains(log.t, n)
    faults = checked_faults(log, tau, model)
    ok = np.ones(len(log.t), dtype=bool)
    ok[[k for k, _ in faults]] = False
    check_units(log, cfg, ok)
    step = float(np.median(np.diff(log.t)))
    if np.any(K * step > MAX_K_STEP):
        raise ConfigError(
            f"{log.path.name}: observer.K = {K.tolist()} 1/s: K·T_s must be <= {MAX_K_STEP:g}"
            " at this log's step"
            f" T_s = {step:g} s (a time constant shorter than half a sample is noise)"
        )
    return CheckedLog(log, tau, K, faults, ok, step)


def signals(cfg: RobotFile, model: PinocchioModel, path: str | Path) -> Signals:
    """Read ``path`` with the robot's log format (:func:`check_log`) and run the observer
    over it.

    ``q̈`` is the backward difference of ``q̇`` over the actual steps, unfiltered: a filter
    would delay the acceleration term of the threshold behind the residual, which reacts to
    an abrupt stop within one sample (cross-validation on the UR10e logs: with a 0.1 s
    filter the stop at the end of a fast trajectory crosses the threshold)."""
    checked = check_log(cfg, model, path)
    log, tau, K, faults, ok = checked.log, checked.tau, checked.K, checked.faults, checked.ok
    r = np.full_like(log.qd, np.nan)
    try:
        with np.errstate(over="ignore", invalid="ignore"):
            p, alpha, gravity = model.batch_terms(log.q[ok], log.qd[ok])
            r[ok] = residual_batch(
                model, K, log.t[ok], log.q[ok], log.qd[ok], tau[ok], terms=(p, alpha)
            )
    except ResidualOverflow as exc:
        row = log.row(int(np.flatnonzero(ok)[exc.row]))
        raise ConfigError(
            f"{log.path.name}: the residual overflows by row {row}:"
            " the numbers of the robot file (friction, gravity, inertias, observer.K) or of the"
            " log are beyond physical ones"
        ) from None
    # q̈ over the valid samples' real steps; a fault holds its predecessor's q̇, q̈, τ and load
    qdd, load = np.zeros_like(log.qd), np.empty_like(log.q)
    qdd[np.flatnonzero(ok)[1:]] = np.diff(log.qd[ok], axis=0) / np.diff(log.t[ok])[:, None]
    load[ok] = gravity
    held = last_valid(ok)
    rows = tuple((log.row(k), message) for k, message in faults)
    return Signals(
        log, log.t, log.qd[held], qdd[held], tau[held], r, K, load[held], rows,
        None if ok.all() else ok,
    )  # fmt: skip


def checked_faults(log: JointLog, tau: FloatArray, model: PinocchioModel) -> list[tuple[int, str]]:
    """The sensor faults of a log (:func:`~sensorless.core.faults.log_faults` against the
    robot's limits, and time steps under 1 µs); a log that is mostly faults is refused: a
    wrong unit or column is likelier than a sensor failing half the time."""
    faults: dict[int, str] = dict(log_faults(log.t, log.q, log.qd, tau, sensor_limits(model)))
    for k in (int(i) + 1 for i in np.flatnonzero(np.diff(log.t) < MIN_STEP)):
        faults.setdefault(
            k, f"t = {float(log.t[k])!r} s is under {MIN_STEP:g} s after the last row"
        )
    if len(faults) > len(log.t) // 2:
        k = min(faults.keys())
        raise LogError(
            f"{log.path.name}: {len(faults)} of {len(log.t)} samples are sensor faults (first:"
            f" row {log.row(k)}: {faults[k]}): rather a wrong unit or column in [log]"
            " (angle_unit, time_unit, the columns) or robot.drive_gains than faults"
        )
    return sorted(faults.items())


def check_units(
    log: JointLog, cfg: RobotFile, ok: np.ndarray | None = None, speed: float = 0.05
) -> None:
    """A measured velocity must be the derivative of the measured position: over the valid
    samples (``ok``) of joints that really move (their range > 0.05 rad: not an encoder's
    flicker) where either exceeds ``speed`` [rad/s] (at least 20 of them), the median ratio
    of ``q̇`` to ``Δq/Δt`` must lie in [0.5, 2] — else a unit or a column of ``[log]`` is wrong
    (a time in ms read as s gives 1000), and every result would be."""
    if not log.qd_measured or len(log.t) < 3:
        return
    ok = np.ones(len(log.t), dtype=bool) if ok is None else ok
    pair = ok[1:] & ok[:-1]
    dq = np.diff(log.q, axis=0) / np.diff(log.t)[:, None]
    qd = log.qd[1:]
    span = log.q[ok].max(axis=0) - log.q[ok].min(axis=0)
    moving = ((np.abs(dq) > speed) | (np.abs(qd) > speed)) & (span > 0.05) & pair[:, None]
    moving &= np.abs(dq) > 1e-12
    if np.count_nonzero(moving) < 20:
        return
    scale = float(np.median(qd[moving] / dq[moving]))
    if not 0.5 <= scale <= 2.0:
        fmt = cfg.log
        raise LogError(
            f"{log.path.name}: the measured velocity (log.qd) is {scale:.3g} times the"
            f" derivative of log.q over log.time: a unit or a column is wrong (log.time_unit ="
            f" {fmt.time_unit!r}, log.angle_unit = {fmt.angle_unit!r}, columns qd ="
            f" {list(fmt.qd)})"
        )


def refuse_faults(run: Signals, purpose: str) -> None:
    """``LogError`` naming the first faulty rows of a log where none may be."""
    if run.faults:
        first = "; ".join(f"row {row}: {msg}" for row, msg in run.faults[:3])
        more = f" (and {len(run.faults) - 3} more)" if len(run.faults) > 3 else ""
        raise LogError(
            f"{run.log.path.name}: {len(run.faults)} sensor fault(s), {first}{more}. A log"
            f" for {purpose} must be clean: remove these rows, or leave the log out"
        )


# ------------------------------------------------------------------------ calibration
GAP_STEPS = 10  # a step longer than this many median steps is a gap in the log


def time_gap(log: JointLog) -> str | None:
    """The longest step of a log if it is a gap (over :data:`GAP_STEPS` median steps), as
    "<log>: <step> s between rows <a> and <b> (median step <m> s)", else None."""
    steps = np.diff(log.t)
    k, median = int(np.argmax(steps)), float(np.median(steps))
    if not steps[k] > GAP_STEPS * median:
        return None
    return (
        f"{log.path.name}: {steps[k]:.4g} s between rows {log.row(k)} and"
        f" {log.row(k + 1)} (median step {median:.3g} s)"
    )
