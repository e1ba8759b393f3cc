"""Offline collision analysis of recorded logs: residuals, threshold calibration, events.

Data flow: log CSV → :func:`~sensorless.offline.logfile.read_log` → torque (drive gains ×
current) → batch residual (:mod:`sensorless.core.batch`, same arithmetic as the per-sample
observer) → state-dependent two-level thresholds (:mod:`sensorless.core.thresholds`) →
events. Times are relative to each log's first sample.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from sensorless.config import ConfigError, build_table, read_toml
from sensorless.core.batch import ResidualOverflow, residual_batch
from sensorless.core.events import MERGE_GAP, EventTracker
from sensorless.core.faults import MIN_STEP, SensorLimits, log_faults
from sensorless.core.model import FloatArray
from sensorless.core.observer import MAX_K_STEP
from sensorless.core.pinocchio_model import PinocchioModel
from sensorless.core.thresholds import StateThresholds, fit_envelope, running_max
from sensorless.offline.jointlog import JointLog, LogError
from sensorless.offline.labels import Label, combine, score
from sensorless.offline.logfile import read_log
from sensorless.offline.robot import RobotConfig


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


def check_log(cfg: RobotConfig, model: PinocchioModel, path: str | Path) -> CheckedLog:
    """Read ``path`` and refuse what no command could use right: joints other than the
    model's, mostly faults (:func:`checked_faults`), units that disagree
    (:func:`check_units`: a time in ms gives q̇ 1000 × Δq/Δt), gains with ``K·T_s`` over
    :data:`MAX_K_STEP`. ``LogError`` / ``ConfigError`` naming the file and the key."""
    log = read_log(path, cfg.log, model.joint_names)
    n = model.n
    if log.q.shape[1] != n:
        raise ConfigError(f"log.q has {log.q.shape[1]} columns, the model {n} joints")
    tau = cfg.torque_from(log.effort) if log.effort_is_current else log.effort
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


def signals(cfg: RobotConfig, model: PinocchioModel, path: str | Path) -> Signals:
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
    log: JointLog, cfg: RobotConfig, ok: np.ndarray | None = None, speed: float = 0.05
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
@dataclass(frozen=True)
class CalibrationSettings:
    """Choices of :func:`calibrate` (defaults in parentheses): stiction-band weight ``beta``
    (1.2: static friction above the Coulomb level, as a Stribeck curve has it; with 1.0 a
    joint at rest in a held-out moving log exceeded the band by 0.1 N·m), its width
    ``v_band`` [rad/s] (0.05), ``margin`` (2.0: the smallest
    with no event on the held-out logs of both cross-validation folds), ``collision_factor``
    (2.0), ``load_term`` (True: the level grows with the joint's gravity load ``|g_i(q)|``,
    :mod:`sensorless.core.thresholds`)."""

    beta: float = 1.2
    v_band: float = 0.05
    margin: float = 2.0
    collision_factor: float = 2.0
    load_term: bool = True


MIN_CALIBRATION_HOLDS = 10  # calibration logs must span this many peak-hold windows


GAP_STEPS = 10  # a step longer than this many median steps is a gap in the log


def time_gap(log: JointLog) -> str | None:
    """The longest step of a log if it is a gap (over :data:`GAP_STEPS` median steps), as
    "<log>: <step> s between rows <a> and <b> (median step <m> s)", else None."""
    run = log
    steps = np.diff(log.t)
    k, median = int(np.argmax(steps)), float(np.median(steps))
    if not steps[k] > GAP_STEPS * median:
        return None
    return (
        f"{run.path.name}: {steps[k]:.4g} s between rows {run.row(k)} and"
        f" {run.row(k + 1)} (median step {median:.3g} s)"
    )


def calibration_notes(runs: list[Signals]) -> list[str]:
    """What the user must know of the calibration logs: no motion at all (the speed terms
    come out 0 and any motion will read as contact)."""
    notes = []
    speed = max(float(np.linalg.norm(s.qd, axis=1).max()) for s in runs)
    if speed < 0.05:
        notes.append(
            f"the calibration logs hold no motion (‖q̇‖ <= {speed:.3g} rad/s): the speed terms"
            " are 0, so analyzing a moving log will read its model error as contact; add"
            " free-motion logs"
        )
    return notes


def calibrate(
    cfg: RobotConfig, model: PinocchioModel, runs: list[Signals], settings: CalibrationSettings
) -> StateThresholds:
    """Thresholds from contact-free logs (their envelope times the margin)."""
    if not runs:
        raise ValueError("calibrate needs at least one contact-free log")
    for run in runs:
        refuse_faults(run, "calibration")
        gap = time_gap(run.log)
        if gap is not None:
            raise LogError(f"{gap}: a calibration log must not jump; split it at the gap")
    K = float(np.max(runs[0].K))
    for run in runs[1:]:
        if not np.allclose(run.K, runs[0].K, rtol=1e-6):
            raise ConfigError(
                f"{run.log.path.name}: its observer gains {run.K.tolist()} differ from"
                f" {runs[0].K.tolist()} of {runs[0].log.path.name} (logs at other rates): give"
                " observer.K in the robot file, or calibrate on logs of one rate"
            )
    steps = np.concatenate([np.diff(s.t) for s in runs])
    hold_s = 3.0 / K  # the peak hold: three observer time constants
    hold_samples = max(1, round(hold_s / float(np.median(steps))))
    total = sum(len(s.t) for s in runs)
    if total < MIN_CALIBRATION_HOLDS * hold_samples:
        raise LogError(
            f"calibration needs at least {MIN_CALIBRATION_HOLDS * hold_samples} samples"
            f" ({MIN_CALIBRATION_HOLDS} peak holds of {hold_samples}); the logs have {total}:"
            " an envelope over fewer says nothing about the next motion"
        )
    if cfg.friction is None or model.friction is None:
        raise ConfigError("[friction] is needed: the stiction band is its Coulomb level")
    coulomb = model.friction.coulomb_level  # scaled, as modelled
    proto = StateThresholds(
        a=(0.0,) * model.n,
        b=(0.0,) * model.n,
        c=(0.0,) * model.n,
        coulomb=tuple(coulomb),
        beta=settings.beta,
        v_band=settings.v_band,
        hold_samples=hold_samples,
        margin=settings.margin,
        collision_factor=settings.collision_factor,
    )
    held = np.concatenate(
        [running_max(proto.features(s.qd, s.qdd, s.load), hold_samples) for s in runs]
    )
    r = np.concatenate([s.r for s in runs])
    a, b, c, d = fit_envelope(r, held, coulomb, settings.beta, settings.load_term)
    return replace(
        proto, a=tuple(a), b=tuple(b), c=tuple(c), d=tuple(d) if settings.load_term else ()
    )


def constant_thresholds(runs: list[Signals], margin: float) -> FloatArray:
    """The baseline: one constant per joint, ``margin × max |r|`` over the logs (n,)."""
    return margin * np.max(np.abs(np.concatenate([s.r for s in runs])), axis=0)


def false_alarm_time(run: Signals, level: FloatArray) -> float:
    """Time [s] during which some ``|r_i|`` exceeds its level (``(N, n)`` or ``(n,)``) in a
    contact-free log: each flagged sample counts for the step that follows it."""
    over = np.any(np.abs(run.r) > level, axis=1)
    dt = np.append(np.diff(run.t), 0.0)
    return float(np.sum(dt[over]))


# -------------------------------------------------------------- thresholds TOML file
def coverage(runs: list[Signals]) -> dict[str, list[float]]:
    """The state region the calibration logs cover, in what the thresholds depend on:
    largest ``‖q̇‖`` [rad/s] and ``‖q̈‖`` [rad/s²], per joint the largest gravity load
    ``|g_i|`` [N·m] and the largest residual ``|r_i|`` [N·m] (what the levels are checked
    against, :func:`check_levels`). A log beyond it is analyzed with thresholds extrapolated
    past their data."""
    qd = np.concatenate([s.qd for s in runs])
    qdd = np.concatenate([s.qdd for s in runs])
    load = np.concatenate([np.abs(s.load) for s in runs])
    return {
        "qd_norm_max": [float(np.linalg.norm(qd, axis=1).max())],
        "qdd_norm_max": [float(np.linalg.norm(qdd, axis=1).max())],
        "load_max": [float(v) for v in load.max(axis=0)],
        "r_max": [float(v) for v in np.nanmax(np.abs(np.concatenate([s.r for s in runs])), axis=0)],
    }


COVERAGE_SLACK = 0.1  # relative (speeds, load) and rad (positions) beyond the covered region


def coverage_warning(run: Signals, cov: dict[str, list[float]]) -> dict[str, str] | None:
    """A ``leaves_calibrated_region`` warning if samples of ``run`` lie beyond ``cov`` (by
    :data:`COVERAGE_SLACK`) in a feature the thresholds depend on — speed, acceleration,
    a joint's gravity load (a pose matters through its load) —: how many, and which."""
    s = 1.0 + COVERAGE_SLACK

    def bound(key: str, floor: float) -> FloatArray:  # a floor: a zero load is no range
        return np.maximum(s * np.array(cov[key]), np.array(cov[key]) + floor)

    checks = {
        "‖q̇‖": (np.linalg.norm(run.qd, axis=1)[:, None], bound("qd_norm_max", 0.01)),
        "‖q̈‖": (np.linalg.norm(run.qdd, axis=1)[:, None], bound("qdd_norm_max", 0.1)),
        "|g|": (np.abs(run.load), bound("load_max", 0.1)),
    }
    outside = np.zeros(len(run.t), dtype=bool)
    worst: list[str] = []
    for name, (value, cap) in checks.items():
        over = value > cap
        if over.any():
            outside |= over.any(axis=1)
            j = int(np.argmax((value / cap).max(axis=0)))
            worst.append(
                f"{name}{'' if value.shape[1] == 1 else f'[{j + 1}]'} up to"
                f" {value[:, j].max():.3g} (calibrated up to {cap[j] / s:.3g})"
            )
    if not outside.any():
        return None
    share = float(outside.mean())
    return {
        "code": "leaves_calibrated_region",
        "message": f"{share:.0%} of the samples lie beyond the state region of the calibration"
        f" logs: {'; '.join(worst)}; the thresholds are extrapolated there",
    }


def friction_signature(cfg: RobotConfig) -> list[float]:
    """Every number of the robot's ``[friction]`` (viscous, coulomb, offset, load, scale,
    smooth velocity), as thresholds files record it: thresholds hold for one friction model."""
    fr = cfg.friction
    if fr is None:
        return []
    return [float(v) for v in (*fr.viscous, *fr.coulomb, *fr.offset, *fr.load, *fr.scale,
                               fr.smooth_velocity)]  # fmt: skip


def write_thresholds(
    th: StateThresholds,
    cfg: RobotConfig,
    path: Path,
    note: str,
    runs: list[Signals],
    joint_names: Sequence[str] | None = None,
) -> None:
    """Write ``th`` as TOML, atomically: ``[thresholds]`` with what they hold for — the
    robot name, its ``joint_names`` (default: the model's), the observer gains and the median
    sample period of the calibration logs ``runs``, the ``[friction]`` — and the state region
    the logs cover (``[coverage]``, :func:`coverage`), which bounds the levels a file may
    hold (:func:`check_levels`)."""
    K = runs[0].K
    covered = coverage(runs)
    period = float(np.median(np.concatenate([np.diff(s.t) for s in runs])))
    vec = lambda v: "[" + ", ".join(repr(float(x)) for x in v) + "]"  # noqa: E731  (exact)
    joints = cfg.build_model().joint_names if joint_names is None else joint_names
    text = (
        f"# sensorless calibrate: {note}\n"
        f'robot = "{cfg.name}"\n'
        f"joints = [{', '.join(json.dumps(j) for j in joints)}]   # analyze refuses others\n"
        f"observer_K = {vec(K)}   # 1/s; analyze refuses other gains\n"
        f"sample_period = {period!r}   # s, the logs' median step; analyze refuses other rates\n"
        f"friction_model = {vec(friction_signature(cfg))}   # [friction] it was calibrated with\n\n"
        "[thresholds]   # θ = margin (a + b H‖q̇‖ + c H‖q̈‖ + d H|g(q)|)"
        " + beta coulomb H(exp(−(q̇/v_band)²))\n"
        f"a = {vec(th.a)}   # N·m\n"
        f"b = {vec(th.b)}   # N·m·s/rad\n"
        f"c = {vec(th.c)}   # N·m·s²/rad\n"
        f"d = {vec(th.d or (0.0,) * th.n)}   # per N·m of |g(q)|: the load term\n"
        f"coulomb = {vec(th.coulomb)}   # N·m, from the robot's friction model\n"
        f"beta = {th.beta}\n"
        f"v_band = {th.v_band}   # rad/s\n"
        f"hold_samples = {th.hold_samples}\n"
        f"margin = {th.margin}\n"
        f"collision_factor = {th.collision_factor}\n"
    )
    text += "\n[coverage]   # the state region of the calibration logs (analyze warns beyond)\n"
    text += "".join(f"{k} = {vec(v)}\n" for k, v in covered.items())
    tmp = path.with_name(path.name + ".partial")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)


@dataclass(frozen=True)
class ThresholdsFile:
    """A thresholds file as :func:`read_thresholds` accepted it: the ``thresholds``, the
    observer gains ``K`` (n,) [1/s] they were calibrated with, the calibrated state region
    ``coverage``, the file's ``name`` and the calibration logs' ``sample_period`` [s]."""

    thresholds: StateThresholds
    K: FloatArray
    coverage: dict[str, list[float]]
    name: str
    sample_period: float


def check_gains(log_name: str, K: FloatArray, file: ThresholdsFile, step: float) -> None:
    """A log must be analyzed (or replayed) with the gains ``K`` (n,) [1/s] and at the sample
    period its thresholds were calibrated at (median ``step`` [s] within 5 %): with gains by
    rule a log at another rate gets others, the peak hold counts samples, and a time column
    in the wrong unit shows here first."""
    if not np.allclose(K, file.K, rtol=1e-6):
        raise ConfigError(
            f"{log_name}: observer gains {np.round(K, 6).tolist()} (its rate, by the rule),"
            f" but {file.name} was calibrated with {np.round(file.K, 6).tolist()}: a log at"
            " another rate needs its own calibration"
        )
    if not abs(step - file.sample_period) <= 0.05 * file.sample_period:
        raise ConfigError(
            f"{log_name}: its median time step is {step:.4g} s, but {file.name} was calibrated"
            f" on logs of {file.sample_period:.4g} s (sample_period): a time column in another"
            " unit (log.time_unit), or a log at another rate, which needs its own calibration"
        )


def load_thresholds(path: str | Path, cfg: RobotConfig) -> StateThresholds:
    """The thresholds of a file :func:`read_thresholds` accepts (the robot file's model)."""
    return read_thresholds(path, cfg, cfg.build_model()).thresholds


JUSTIFIED = 10.0  # the envelope at the corner of the covered region, at most × max free |r|


def read_thresholds(path: str | Path, cfg: RobotConfig, model: PinocchioModel) -> ThresholdsFile:
    """Read a thresholds file, once; it must be for this robot — its name, the model's
    unlocked joints in order, observer gains and ``[friction]`` —, and its levels must be
    ones that contact-free data could have given (:func:`check_levels`), else a
    :class:`ConfigError` naming the key."""
    name = Path(path).name
    joint_names = model.joint_names
    data = read_toml(path)
    allowed = {"robot", "joints", "observer_K", "sample_period", "friction_model", "thresholds",
               "coverage"}  # fmt: skip
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ConfigError(f"unknown key {unknown[0]} in {name}")
    if "thresholds" not in data:
        raise ConfigError(f"missing table [thresholds] in {name}")
    if data.get("robot") != cfg.name:
        raise ConfigError(
            f"robot = {data.get('robot')!r} in {name}, but the robot file is {cfg.name!r}:"
            " thresholds are calibrated for one robot"
        )
    joints = list(joint_names)
    if data.get("joints") != joints:
        raise ConfigError(
            f"joints = {data.get('joints')!r} in {name}, but the robot's unlocked joints are"
            f" {joints}: thresholds hold for the joints they were calibrated on; calibrate again"
        )
    K = data.get("observer_K")
    n = len(joints)
    if (
        not isinstance(K, list)
        or len(K) != n
        or not all(isinstance(k, int | float) and not isinstance(k, bool) and k > 0 for k in K)
        or (cfg.observer.K and not np.allclose(K, cfg.observer.K, rtol=1e-6))
    ):
        raise ConfigError(
            f"observer_K = {K!r} in {name} differs from the robot's observer.K ="
            f" {list(cfg.observer.K)}: calibrate again"
        )
    missing = [f.name for f in fields(StateThresholds) if f.name not in data["thresholds"]]
    if missing:  # a default would silently stand in for what calibrate chose
        raise ConfigError(f"missing key thresholds.{missing[0]} in {name}: calibrate again")
    th = build_table(StateThresholds, data["thresholds"], "thresholds")
    if th.n != n:
        raise ConfigError(f"thresholds.a has {th.n} entries in {name}, the robot {n} joints")
    signature = friction_signature(cfg)
    if data.get("friction_model") != signature:
        raise ConfigError(
            f"friction_model in {name} is not the robot file's [friction]"
            f" ({data.get('friction_model')!r} against {signature}): the friction model"
            " changed since the calibration; calibrate again"
        )
    period = data.get("sample_period")
    if isinstance(period, bool) or not isinstance(period, int | float) or not period > 0:
        raise ConfigError(
            f"sample_period = {period!r} in {name}: must be the calibration logs' step > 0 [s],"
            " as calibrate writes it: calibrate again"
        )
    cov = data.get("coverage")
    if not isinstance(cov, dict):
        raise ConfigError(
            f"missing table [coverage] in {name}: it bounds the levels the file may hold;"
            " calibrate again"
        )
    check_levels(th, model, cov, name)
    return ThresholdsFile(th, np.asarray(K, dtype=float), cov, name, float(period))


def check_levels(
    th: StateThresholds, model: PinocchioModel, cov: dict[str, Any], name: str
) -> None:
    """Refuse levels no free-motion residual could justify — an edited file, a wrong
    unit —, by key:

    * ``thresholds.coulomb`` must be the model's Coulomb level (calibrate takes it from there);
    * the collision level at rest, ``collision_factor (margin a + β F_c)``, must be under the
      joint's effort limit: beyond it no contact the arm holds against could latch;
    * with the ``[coverage]`` a calibration writes, the envelope at the corner of the covered
      region, ``a + b ‖q̇‖max + c ‖q̈‖max + d |g|max``, must be within :data:`JUSTIFIED` × the
      largest ``|r|`` of the calibration logs (``r_max``; measured on the UR10e logs: ≤ 3.4 ×)."""
    n = th.n
    if model.friction is not None:
        coulomb = np.asarray(model.friction.coulomb_level, dtype=float)
        if not np.allclose(th.coulomb, coulomb, rtol=1e-9, atol=1e-12):
            raise ConfigError(
                f"thresholds.coulomb = {list(th.coulomb)} in {name} is not the robot's Coulomb"
                f" level {coulomb.tolist()} N·m ([friction]), which calibrate writes: calibrate"
                " again"
            )
    a, b, c = (np.asarray(v, dtype=float) for v in (th.a, th.b, th.c))
    d = np.asarray(th.d or (0.0,) * n, dtype=float)
    rest = th.collision_factor * (th.margin * a + th.beta * np.asarray(th.coulomb, dtype=float))
    effort = np.asarray(model.effort_limit, dtype=float)
    over = np.flatnonzero(np.isfinite(effort) & (effort > 0) & ~(rest < effort))
    if over.size:
        j = int(over[0])
        raise ConfigError(
            f"thresholds.a[{j}] in {name}: the collision level at rest is {rest[j]:.4g} N·m,"
            f" over joint {j + 1}'s effort limit {effort[j]:.4g} N·m: no contact could latch;"
            " these are not calibrated levels: calibrate again"
        )
    try:
        r_max = np.asarray(cov["r_max"], dtype=float).reshape(n)
        corner = (
            a
            + b * float(cov["qd_norm_max"][0])
            + c * float(cov["qdd_norm_max"][0])
            + d * np.asarray(cov["load_max"], dtype=float).reshape(n)
        )
        if not (np.isfinite(corner).all() and np.isfinite(r_max).all()):
            raise ValueError
    except (KeyError, TypeError, ValueError, IndexError):
        raise ConfigError(
            f"[coverage] in {name} must hold finite qd_norm_max, qdd_norm_max, load_max and"
            " r_max as calibrate writes them: calibrate again"
        ) from None
    bad = np.flatnonzero(~(corner <= JUSTIFIED * r_max + 1e-9))
    if bad.size:
        j = int(bad[0])
        raise ConfigError(
            f"thresholds of joint {j + 1} in {name}: the envelope reaches {corner[j]:.4g} N·m in"
            f" the calibrated region, {corner[j] / max(r_max[j], 1e-300):.3g} × the largest"
            f" contact-free |r| of the calibration ({r_max[j]:.4g} N·m, coverage.r_max); at most"
            f" {JUSTIFIED:g} × is what a fit gives: calibrate again"
        )


# --------------------------------------------------------------------------- events
def find_events(
    run: Signals, level: FloatArray, collision_factor: float, merge_gap: float = MERGE_GAP
) -> list[dict[str, Any]]:
    """The contact events of a log (:class:`~sensorless.core.events.EventTracker`, the
    monitor's own finder, so that ``analyze`` and ``monitor`` cannot disagree): where some
    residual is over its lower ``level`` ((N, n) or (n,) [N·m]), gaps of at most ``merge_gap``
    [s] merged, with the upper level ``collision_factor × level``. The tracker is fed the
    flagged samples and, for each gap between two of them, one sample that holds the gap's
    signed peak and whether it crossed the upper level: what its per-sample update keeps of
    them (a faulty sample, r = nan, is no peak)."""
    level = np.broadcast_to(level, run.r.shape)
    r = np.nan_to_num(run.r)
    with np.errstate(invalid="ignore"):
        over: np.ndarray = np.abs(run.r) > level
        upper: np.ndarray = np.any(np.abs(run.r) > collision_factor * level, axis=1)
    flagged = np.flatnonzero(over.any(axis=1))
    tracker = EventTracker(r.shape[1], merge_gap)
    events = []
    none = np.zeros(r.shape[1], dtype=bool)
    for i, k in enumerate(flagged):
        k_prev = int(flagged[i - 1]) if i else k
        if k - k_prev > 1:  # the gap's samples, as one
            gap = r[k_prev + 1 : k]
            peak = gap[np.argmax(np.abs(gap), axis=0), np.arange(gap.shape[1])]
            crossed = bool(upper[k_prev + 1 : k].any())
            closed = tracker.update(float(run.t[k - 1]), peak, none, False, crossed)
            if closed is not None:
                events.append(closed.to_dict())
        closed = tracker.update(float(run.t[k]), r[k], over[k], True, bool(upper[k]))
        if closed is not None:
            events.append(closed.to_dict())
    last = tracker.flush()
    if last is not None:
        events.append(last.to_dict())
    return events


def summarize_log(
    run: Signals, th: StateThresholds, events: list[dict[str, Any]]
) -> dict[str, Any]:
    """``summary.json`` content of ``sensorless analyze``."""
    # the first sample over the collision level: when a live monitor latches
    with np.errstate(invalid="ignore"):  # faulty samples have r = nan: never over
        level = th.collision_factor * run.levels(th)
        over = np.any(np.abs(run.r) > level, axis=1)
    first_collision = round(float(run.t[np.argmax(over)]), 4) if over.any() else None
    warnings = []
    if run.faults:
        first = run.faults[0]
        warnings.append(
            {
                "code": "sensor_fault",
                "message": f"{len(run.faults)} sample(s) are sensor faults, not contacts, and"
                f" were skipped; first: row {first[0]}: {first[1]}",
            }
        )
    if run.faults:
        rows = (
            run.log.rows if run.log.rows is not None else run.log.first_row + np.arange(len(run.t))
        )
        sample_of = {int(r): k for k, r in enumerate(rows)}
        idx = np.array([sample_of[r] for r, _ in run.faults])
        breaks = np.flatnonzero(np.diff(idx) > 1)
        starts, ends = np.r_[idx[0], idx[breaks + 1]], np.r_[idx[breaks], idx[-1]]
        k = int(np.argmax(ends - starts))
        a, b = int(starts[k]), int(ends[k])
        blind = float(run.t[min(b + 1, len(run.t) - 1)] - run.t[max(a - 1, 0)])
        if blind > GAP_STEPS * float(np.median(np.diff(run.t))):
            warnings.append(
                {
                    "code": "sensor_fault_span",
                    "message": f"rows {run.log.row(a)}–{run.log.row(b)} are all faults: for"
                    f" {blind:.3g} s ({run.t[a]:.3f}–{run.t[b]:.3f} s) no contact could be seen",
                }
            )
    if run.log.rows_moved:
        warnings.append(
            {
                "code": "rows_sorted",
                "message": f"{run.log.rows_moved} row(s) were out of time order and were put in"
                " order (log.sort_time = true)",
            }
        )
    gap = time_gap(run.log)
    if gap is not None:
        warnings.append(
            {"code": "time_gap", "message": f"{gap}: the residual across it is unreliable"}
        )
    return {
        "log": run.log.path.name,
        "samples": len(run.t),
        "sensor_faults": [{"row": row, "message": msg} for row, msg in run.faults[:100]],
        "sensor_fault_count": len(run.faults),
        "warnings": warnings,
        "duration_s": round(float(run.t[-1]), 4),
        "velocity": "measured" if run.log.qd_measured else "differentiated from q",
        "events": events,
        "collision_latched_at_s": first_collision,
        "max_abs_residual_nm": [round(float(v), 3) for v in np.nanmax(np.abs(run.r), axis=0)],
        "threshold_model": "margin (a + b H‖q̇‖ + c H‖q̈‖ + d H|g(q)|) + beta F_c H(w)",
        "margin": th.margin,
        "collision_factor": th.collision_factor,
    }


MARGINS = (0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 2.5, 3.0)


def roc(
    th: StateThresholds,
    calibration: list[Signals],
    holdout: list[Signals],
    contact: list[Signals],
    margins: tuple[float, ...] = MARGINS,
    labels: dict[str, list[Label]] | None = None,
) -> list[dict[str, float]]:
    """Per margin: false-alarm time [s] summed over the held-out contact-free logs, and the
    number of events found in logs with contacts, for the state-dependent thresholds and for
    the constant baseline (``margin × max |r|`` of the calibration logs). With ``labels``
    (file name → labelled contacts; a log without any is contact-free) also the real ROC
    over the held-out and contact logs: detection rate and false alarms per minute of
    contact-free time (:mod:`sensorless.offline.labels`, collision level)."""
    rows = []
    for m in margins:
        state = replace(th, margin=m)
        const = constant_thresholds(calibration, m)
        row = {
            "margin": m,
            "false_alarm_s_state": sum(false_alarm_time(s, s.levels(state)) for s in holdout),
            "false_alarm_s_constant": sum(false_alarm_time(s, const) for s in holdout),
        }
        if contact:
            row["events_state"] = sum(
                len(find_events(s, s.levels(state), th.collision_factor)) for s in contact
            )
            row["events_constant"] = sum(
                len(find_events(s, const, th.collision_factor)) for s in contact
            )
        if labels is not None:
            for kind, level_of in (
                ("state", lambda s, state=state: s.levels(state)),
                ("constant", lambda s, const=const: const),
            ):
                scores = [
                    score(
                        find_events(s, level_of(s), th.collision_factor),
                        labels.get(s.log.path.name, []),
                        float(s.t[-1]),
                        collisions_only=True,
                    )
                    for s in holdout + contact
                ]
                total = combine(scores)
                row[f"detection_rate_{kind}"] = total["detection_rate"]
                row[f"false_alarms_per_min_{kind}"] = total["false_alarms_per_min"]
        rows.append(row)
    return rows


def torque_prediction_rms(
    cfg: RobotConfig, path: str | Path, friction: bool, identified: bool
) -> FloatArray:
    """RMS over a log of ``τ_measured − (M q̈ + C q̇ + g + τ_friction)`` per joint (n,)
    [N·m], with or without the friction model and with the identified ``[[links]]`` or the
    URDF inertias; ``q̈`` as in :func:`signals`. Shows what each part of the model is worth."""
    model = cfg.build_model(friction=friction, identified=identified)
    run = signals(cfg, model, path)
    pred = np.array(
        [
            model.M(q) @ a + model.nle(q, v)
            for q, v, a in zip(run.log.q, run.qd, run.qdd, strict=True)
        ]
    )
    if model.friction is not None:
        pred += model.friction.torque(run.qd, run.load)
    return np.sqrt(np.mean((run.tau - pred) ** 2, axis=0))
