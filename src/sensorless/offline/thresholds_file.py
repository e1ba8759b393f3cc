"""The thresholds TOML file: written by ``calibrate`` (:func:`write_thresholds`), read
once by every command that uses it (:func:`read_thresholds`), refused when it is for
another robot, rate or friction model, or holds levels no contact-free residual justifies
(:func:`check_levels`)."""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from sensorless.config import ConfigError, build_table, read_toml
from sensorless.core.model import FloatArray
from sensorless.core.pinocchio_model import PinocchioModel
from sensorless.core.thresholds import StateThresholds
from sensorless.offline.calibration import coverage
from sensorless.offline.robot import RobotFile
from sensorless.offline.signals import Signals


def friction_signature(cfg: RobotFile) -> list[float]:
    """Every number of the robot's ``[friction]`` (viscous, coulomb, offset, load, scale,
    smooth velocity, Stribeck level and velocity), as thresholds files record it: thresholds
    hold for one friction model."""
    fr = cfg.spec.friction
    if fr is None:
        return []
    offset = fr.offset or (0.0,) * len(fr.viscous)  # given as zeros or left out: the same
    numbers = (*fr.viscous, *fr.coulomb, *offset, *fr.load, *fr.scale, fr.smooth_velocity,
               *fr.stribeck, *fr.stribeck_velocity)  # fmt: skip
    return [float(v) for v in numbers]


def write_thresholds(
    th: StateThresholds,
    cfg: RobotFile,
    path: Path,
    note: str,
    runs: list[Signals],
    joint_names: Sequence[str] | None = None,
    per_joint: list[dict[str, Any]] | None = None,
) -> None:
    """Write ``th`` as TOML, atomically: ``[thresholds]`` with what they hold for — the
    robot name, its ``joint_names`` (default: the model's), the observer gains and the median
    sample period of the calibration logs ``runs``, the ``[friction]`` — and the state region
    the logs cover (``[coverage]``, :func:`coverage`), which bounds the levels a file may
    hold (:func:`check_levels`); with ``per_joint`` (the held-out choice of
    :func:`~sensorless.offline.validation.choose_per_joint`) a ``[selection]`` table of every
    candidate model's held-out figures per joint."""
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
        f"d = {vec(th.d)}   # per N·m of |g(q)|: the load term (none: no term)\n"
        f"e = {vec(th.e)}   # N·m·s/rad per rad/s of the joint's own |q̇_i| (none: no term)\n"
        f"coulomb = {vec(th.coulomb)}   # N·m, from the robot's friction model\n"
        f"beta = {th.beta}\n"
        f"v_band = {th.v_band}   # rad/s\n"
        f"hold_samples = {th.hold_samples}\n"
        f"margin = {th.margin}\n"
        f"collision_factor = {th.collision_factor}\n"
        f"models = [{', '.join(json.dumps(m) for m in th.models)}]"
        "   # per joint: state | state_no_load | constant (none: state)\n"
        f"margins = {vec(th.margins)}   # per joint (none: margin)\n"
    )
    if per_joint:
        text += (
            "\n[selection]   # per joint and candidate, held out: the margin with no false"
            " alarm (-1: none; then the least), the false-alarm time there [s] and the mean"
            " level [N·m]\n"
        )
        for cand in per_joint[0]["candidates"]:
            rows = [j["candidates"][cand] for j in per_joint]
            margins = [-1.0 if r["margin"] is None else r["margin"] for r in rows]
            text += f"{cand}_margin = {vec(margins)}\n"
            text += f"{cand}_false_alarm_s = {vec([r['false_alarm_s'] for r in rows])}\n"
            text += f"{cand}_mean_level_nm = {vec([r['mean_level_nm'] for r in rows])}\n"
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


def load_thresholds(path: str | Path, cfg: RobotFile) -> StateThresholds:
    """The thresholds of a file :func:`read_thresholds` accepts (the robot file's model)."""
    return read_thresholds(path, cfg, cfg.build_model()).thresholds


JUSTIFIED = 10.0  # the envelope at the corner of the covered region, at most × max free |r|


def read_thresholds(path: str | Path, cfg: RobotFile, model: PinocchioModel) -> ThresholdsFile:
    """Read a thresholds file, once; it must be for this robot — its name, the model's
    unlocked joints in order, observer gains and ``[friction]`` —, and its levels must be
    ones that contact-free data could have given (:func:`check_levels`), else a
    :class:`ConfigError` naming the key."""
    name = Path(path).name
    joint_names = model.joint_names
    data = read_toml(path)
    allowed = {"robot", "joints", "observer_K", "sample_period", "friction_model", "thresholds",
               "coverage", "selection"}  # fmt: skip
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
    optional = {"models", "margins", "e"}  # absent (files before them): what they default to
    missing = [f.name for f in fields(StateThresholds)
               if f.name not in data["thresholds"] and f.name not in optional]  # fmt: skip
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
    * the collision level at rest, ``collision_factor (m_i a_i + β F_c)``, must be under the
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
    ma, _, _, band, _, _ = th.coefficients()
    rest = th.collision_factor * (ma + band)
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
            + np.asarray(th.e or (0.0,) * n, dtype=float)
            * np.asarray(cov.get("qd_abs_max", cov["qd_norm_max"] * n), dtype=float).reshape(n)
        )
        if not (np.isfinite(corner).all() and np.isfinite(r_max).all()):
            raise ValueError
        if "reversal_load_max" in cov:  # files before it lack it
            turns = np.asarray(cov["reversal_load_max"], dtype=float).reshape(n)
            if not (np.isfinite(turns).all() and (turns >= 0).all()):
                raise ValueError
    except (KeyError, TypeError, ValueError, IndexError):
        raise ConfigError(
            f"[coverage] in {name} must hold finite qd_norm_max, qdd_norm_max, load_max and"
            " r_max (and qd_abs_max, reversal_load_max, one per joint) as calibrate writes"
            " them: calibrate again"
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
