"""Thresholds from contact-free logs: the envelope fit (:func:`calibrate`), the constant
baseline, the false-alarm time, and the state region the logs cover (:func:`coverage`)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from sensorless.config import ConfigError
from sensorless.core.model import FloatArray
from sensorless.core.pinocchio_model import PinocchioModel
from sensorless.core.thresholds import StateThresholds, fit_envelope, running_max
from sensorless.offline.jointlog import LogError
from sensorless.offline.robot import RobotFile
from sensorless.offline.signals import Signals, refuse_faults, time_gap


@dataclass(frozen=True)
class CalibrationSettings:
    """Choices of :func:`calibrate` (defaults in parentheses): stiction-band weight ``beta``
    (1.2: static friction above the Coulomb level, as a Stribeck curve has it; with 1.0 a
    joint at rest in a held-out moving log exceeded the band by 0.1 N·m), its width
    ``v_band`` [rad/s] (0.05), ``margin`` (2.0: the smallest
    with no event on the held-out logs of both cross-validation folds), ``collision_factor``
    (2.0), ``load_term`` (True: the level grows with the joint's gravity load ``|g_i(q)|``,
    :mod:`sensorless.core.thresholds`), ``own_speed`` (False: no ``e_i H|q̇_i|`` term; the
    per-joint choice of :func:`candidates` fits it)."""

    beta: float = 1.2
    v_band: float = 0.05
    margin: float = 2.0
    collision_factor: float = 2.0
    load_term: bool = True
    own_speed: bool = False


MIN_CALIBRATION_HOLDS = 10  # calibration logs must span this many peak-hold windows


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
    cfg: RobotFile, model: PinocchioModel, runs: list[Signals], settings: CalibrationSettings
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
    if cfg.spec.friction is None or model.friction is None:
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
    a, b, c, d, e = fit_envelope(
        r, held, coulomb, settings.beta, settings.load_term, settings.own_speed
    )
    return replace(
        proto,
        a=tuple(a),
        b=tuple(b),
        c=tuple(c),
        d=tuple(d) if settings.load_term else (),
        e=tuple(e) if settings.own_speed else (),
    )


def candidates(
    cfg: RobotFile, model: PinocchioModel, runs: list[Signals], settings: CalibrationSettings
) -> dict[str, StateThresholds]:
    """Every threshold model a joint may get, fitted on ``runs`` at margin 1, each on all
    joints (:data:`~sensorless.core.thresholds.MODELS`): ``"state"`` (with the load term; left
    out when ``settings.load_term`` is off), ``"state_no_load"`` (both with the joint's own
    speed term) and ``"constant"`` (``a`` = the largest ``|r_i|``, nothing else)."""
    one = replace(settings, margin=1.0, own_speed=True)
    no_load = calibrate(cfg, model, runs, replace(one, load_term=False))
    n = model.n
    out = {"state_no_load": replace(no_load, models=("state_no_load",) * n)}
    if settings.load_term:
        out["state"] = replace(calibrate(cfg, model, runs, one), models=("state",) * n)
    zero = (0.0,) * n
    out["constant"] = replace(
        no_load,
        a=tuple(float(v) for v in constant_thresholds(runs, 1.0)),
        b=zero,
        c=zero,
        d=(),
        e=(),
        models=("constant",) * n,
    )
    return out


def compose(
    fits: dict[str, StateThresholds], models: list[str], margins: list[float]
) -> StateThresholds:
    """One set of thresholds, joint ``i`` taking model ``models[i]`` of ``fits`` (as
    :func:`candidates` gives them) at margin ``margins[i]``."""
    first = next(iter(fits.values()))
    n = first.n
    rows = {k: [getattr(fits[models[i]], k)[i] for i in range(n)] for k in ("a", "b", "c")}
    d = [fits[m].d[i] if fits[m].d else 0.0 for i, m in enumerate(models)]
    e = [fits[m].e[i] if fits[m].e else 0.0 for i, m in enumerate(models)]
    return replace(
        first,
        a=tuple(rows["a"]),
        b=tuple(rows["b"]),
        c=tuple(rows["c"]),
        d=tuple(d) if any(d) else (),
        e=tuple(e) if any(e) else (),
        models=tuple(models),
        margins=tuple(float(m) for m in margins),
        margin=float(max(margins)),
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


REVERSAL_SPEED = 0.05  # rad/s: a reversal goes from above it one way to above it the other


def reversals(qd: FloatArray) -> list[np.ndarray]:
    """Per joint, the sample indices at which its velocity reverses: ``q̇_i`` reaches
    :data:`REVERSAL_SPEED` in the direction opposite to the last time it did (so the flicker
    of a joint at rest is none). ``qd`` (N, n) [rad/s]."""
    out = []
    for v in qd.T:
        state = np.where(v > REVERSAL_SPEED, 1, np.where(v < -REVERSAL_SPEED, -1, 0))
        moving = np.flatnonzero(state)
        if moving.size < 2:
            out.append(np.zeros(0, dtype=int))
            continue
        flips = np.flatnonzero(np.diff(state[moving]) != 0) + 1
        out.append(moving[flips])
    return out


def reversal_load_max(runs: list[Signals]) -> list[float]:
    """Per joint, the largest gravity load ``|g_i|`` [N·m] under which it reversed in
    ``runs`` (0 where it never did)."""
    n = runs[0].qd.shape[1]
    top = np.zeros(n)
    for s in runs:
        for i, idx in enumerate(reversals(s.qd)):
            if idx.size:
                top[i] = max(top[i], float(np.abs(s.load[idx, i]).max()))
    return top.tolist()


# -------------------------------------------------------------- thresholds TOML file
def coverage(runs: list[Signals]) -> dict[str, list[float]]:
    """The state region the calibration logs cover, in what the thresholds depend on:
    largest ``‖q̇‖`` [rad/s] and ``‖q̈‖`` [rad/s²], per joint the largest ``|q̇_i|`` [rad/s]
    (what the own-speed term reaches), the largest gravity load
    ``|g_i|`` [N·m], the largest load it reversed under (:func:`reversal_load_max`) and the
    largest residual ``|r_i|`` [N·m] (what the levels are checked against,
    :func:`check_levels`). A log beyond it is analyzed with thresholds extrapolated past
    their data."""
    qd = np.concatenate([s.qd for s in runs])
    qdd = np.concatenate([s.qdd for s in runs])
    load = np.concatenate([np.abs(s.load) for s in runs])
    return {
        "qd_norm_max": [float(np.linalg.norm(qd, axis=1).max())],
        "qd_abs_max": [float(v) for v in np.abs(qd).max(axis=0)],
        "qdd_norm_max": [float(np.linalg.norm(qdd, axis=1).max())],
        "load_max": [float(v) for v in load.max(axis=0)],
        "reversal_load_max": reversal_load_max(runs),
        "r_max": [float(v) for v in np.nanmax(np.abs(np.concatenate([s.r for s in runs])), axis=0)],
    }


COVERAGE_SLACK = 0.1  # relative (speeds, load) and rad (positions) beyond the covered region


def coverage_warning(run: Signals, cov: dict[str, list[float]]) -> dict[str, str] | None:
    """A ``leaves_calibrated_region`` warning if samples of ``run`` lie beyond ``cov`` (by
    :data:`COVERAGE_SLACK`) in a feature the thresholds depend on — speed, acceleration,
    a joint's gravity load (a pose matters through its load) —, or a joint reverses under a
    load above every reversal of the calibration (where friction holds what no calibration
    log showed): how many, and which."""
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
    parts = []
    if outside.any():
        parts.append(
            f"{outside.mean():.0%} of the samples lie beyond the state region of the calibration"
            f" logs: {'; '.join(worst)}"
        )
    if "reversal_load_max" in cov:  # files written before it lack it
        cap = bound("reversal_load_max", 1.0)
        found = []
        for i, idx in enumerate(reversals(run.qd)):
            loads = np.abs(run.load[idx, i])
            beyond = loads > cap[i]
            if beyond.any():
                seen = cov["reversal_load_max"][i]
                found.append(
                    f"joint {i + 1} reverses {int(beyond.sum())} time(s) under |g| up to"
                    f" {loads.max():.3g} N·m (calibrated reversals up to {seen:.3g})"
                )
        if found:
            parts.append("; ".join(found))
    if not parts:
        return None
    return {
        "code": "leaves_calibrated_region",
        "message": "; ".join(parts) + "; the thresholds are extrapolated there",
    }
