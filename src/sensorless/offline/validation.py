"""Held-out validation of thresholds, built into ``calibrate``: by log, by day, by motion type.

Thresholds hugging the files they were fitted on are worth nothing on the next motion or
the next day. So the calibration logs are split into folds — one per log, per recording
day or per motion type (``--folds``, the day and motion of each log from ``--meta``) —; per
fold the thresholds are fitted on the other folds and scored on it: false-alarm time on its
contact-free logs, and contacts found in the contact logs (with labels: detected over
labelled, and false alarms per minute). Every threshold model is scored the same way — the
state-dependent one with and without its load term, and the constant baseline (``margin ×
max |r|`` per joint of the training folds) — at every margin of a grid, and **per joint**:

* a joint's held-out false-alarm time is the time its ``|r_i|`` is over its level in the
  held-out logs, summed over the folds;
* its held-out mean level [N·m] is the contact torque the level asks for, averaged over
  the held-out samples: the lower, the smaller the contacts it detects;
* each model's margin is the smallest of the grid with no held-out false alarm on that
  joint; the joint keeps the model whose mean level is lowest there. With no clean margin
  for any model, it keeps the least held-out false-alarm time (then the lowest level).

The constant is always a candidate, so on held-out data the chosen model never asks a
joint for more torque than the constant, at no more false-alarm time. One log alone is
split into :data:`BLOCKS` blocks of time (the folds). The all-joint figures of the
state-dependent and the constant model are kept too (``at_zero_held_out_false_alarm``).
"""

from __future__ import annotations

import csv
import io
import itertools
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from sensorless.config import ConfigError, read_text
from sensorless.core.model import FloatArray
from sensorless.core.pinocchio_model import PinocchioModel
from sensorless.core.thresholds import StateThresholds
from sensorless.offline.analysis import find_events
from sensorless.offline.calibration import (
    CalibrationSettings,
    candidates,
    compose,
    constant_thresholds,
)
from sensorless.offline.jointlog import LogError
from sensorless.offline.labels import Label, combine, score
from sensorless.offline.robot import RobotFile
from sensorless.offline.signals import Signals

GRID = (1.0, 1.25, 1.5, 1.75, 2.0, 2.5, 3.0, 4.0)
FOLD_KINDS = ("file", "day", "motion")
BLOCKS = 4  # folds of a single calibration log: blocks of time


PAYLOAD_COLUMNS = ("payload_kg", "payload_com_x", "payload_com_y", "payload_com_z")


def read_meta(path: str | Path) -> dict[str, dict[str, Any]]:
    """``file name → {"day", "motion", "payload_kg", "payload_com"}`` from a CSV whose header
    is ``file,day,motion`` and, optionally, ``payload_kg`` [kg] and ``payload_com_x``,
    ``_y``, ``_z`` [m] (a payload at the last link, its centre of mass in that link's frame;
    empty cells: no payload, or a centre of mass not known); errors name the row. A payload
    log must give its mass: a row with a centre of mass, or a motion named ``payload``, and
    no ``payload_kg`` is refused."""
    path = Path(path)
    rows = list(csv.reader(io.StringIO(read_text(path, ConfigError))))
    header = [c.strip() for c in rows[0]] if rows else []
    extra = header[3:]
    if header[:3] != ["file", "day", "motion"] or any(c not in PAYLOAD_COLUMNS for c in extra):
        raise ConfigError(
            f"{path.name}: the first row must be the header file,day,motion, optionally"
            f" followed by {','.join(PAYLOAD_COLUMNS)}; got {','.join(header)}"
        )
    out: dict[str, dict[str, Any]] = {}
    for i, row in enumerate(rows[1:], start=2):
        if not "".join(row).strip():
            continue
        cells = [c.strip() for c in row] + [""] * (len(header) - len(row))
        if len(row) > len(header) or not all(cells[:3]):
            raise ConfigError(f"{path.name}: row {i}: expected {','.join(header)}, got {row}")
        name, day, motion = cells[:3]
        if name in out:
            raise ConfigError(f"{path.name}: row {i}: {name} is listed twice")
        got = dict(zip(extra, cells[3:], strict=True))
        entry: dict[str, Any] = {"day": day, "motion": motion, "payload_kg": None,
                                 "payload_com": None}  # fmt: skip
        mass, com = got.get("payload_kg", ""), [got.get(c, "") for c in PAYLOAD_COLUMNS[1:]]
        if not mass and (any(com) or "payload" in motion.lower()):
            raise ConfigError(
                f"{path.name}: row {i}: {name} is a payload log (motion {motion!r}"
                f"{', a centre of mass' if any(com) else ''}) without its mass: give payload_kg"
                " (the known mass fixes the drive gains; a payload of unknown mass cannot be"
                " told from the arm)"
            )
        if mass:
            entry["payload_kg"] = _number(path, i, "payload_kg", mass, positive=True)
            if any(com):
                if not all(com):
                    raise ConfigError(
                        f"{path.name}: row {i}: give all of payload_com_x, _y, _z or none"
                    )
                entry["payload_com"] = tuple(
                    _number(path, i, c, v) for c, v in zip(PAYLOAD_COLUMNS[1:], com, strict=True)
                )
        out[name] = entry
    return out


def _number(path: Path, row: int, column: str, text: str, positive: bool = False) -> float:
    try:
        v = float(text)
    except ValueError:
        v = float("nan")
    if not np.isfinite(v) or (positive and not v > 0):
        unit = "kg, > 0" if positive else "m"
        raise ConfigError(
            f"{path.name}: row {row}: {column} = {text!r}: expected a number ({unit})"
        )
    return v


def time_blocks(run: Signals, blocks: int = BLOCKS) -> list[Signals]:
    """``run`` cut into ``blocks`` consecutive blocks of equal sample count (the folds of a
    single calibration log); each keeps its residual as computed over the whole log."""
    edges = np.linspace(0, len(run.t), blocks + 1).round().astype(int)
    out: list[Signals] = []
    for i0, i1 in itertools.pairwise(edges):
        cut = {k: getattr(run, k)[i0:i1] for k in ("t", "qd", "qdd", "tau", "r", "load")}
        ok = None if run.ok is None else run.ok[i0:i1]
        out.append(replace(run, **cut, ok=ok, label=f"{run.name} [block {len(out) + 1}]"))
    return out


def folds(
    runs: list[Signals], kind: str, meta: dict[str, dict[str, Any]] | None
) -> dict[str, list[int]]:
    """Fold name → indices of ``runs`` in it (``kind`` of :data:`FOLD_KINDS`)."""
    return group([(r.name, r.log.path.name) for r in runs], kind, meta, "the calibration logs")


def group(
    parts: list[tuple[str, str]],
    kind: str,
    meta: dict[str, dict[str, Any]] | None,
    what: str = "the logs",
) -> dict[str, list[int]]:
    """Fold name → indices of ``parts`` — ``(label, file name)`` each — by ``kind`` of
    :data:`FOLD_KINDS` (by file: each label its own fold; by day or motion: the file's row
    of ``meta``); at least two folds, else ``ConfigError``."""
    if kind not in FOLD_KINDS:
        raise ConfigError(f"--folds must be one of {FOLD_KINDS}, got {kind!r}")
    out: dict[str, list[int]] = {}
    for k, (label, name) in enumerate(parts):
        if kind == "file":
            key = label
        else:
            if meta is None or name not in meta:
                raise ConfigError(f"--folds {kind} needs --meta with a row for {name}")
            key = meta[name][kind]
        out.setdefault(key, []).append(k)
    if len(out) < 2:
        raise ConfigError(
            f"--folds {kind}: {what} make {len(out)} fold(s); need >= 2 to hold one out"
        )
    return out


def _detections(
    runs: list[Signals],
    level_of: Any,
    factor: float,
    labels: dict[str, list[Label]] | None,
) -> dict[str, Any]:
    events = [find_events(s, level_of(s), factor) for s in runs]
    out: dict[str, Any] = {"events": sum(len(e) for e in events)}
    if labels is not None:
        total = combine(
            [
                score(e, labels.get(s.log.path.name, []), float(s.t[-1]), collisions_only=True)
                for e, s in zip(events, runs, strict=True)
            ]
        )
        out.update(detected=total["detected"], labels=total["labels"])
        out["false_alarms_per_min"] = total["false_alarms_per_min"]
    return out


def _state_levels(th: Any) -> Any:
    return lambda s: s.levels(th)


def _constant_levels(const: FloatArray) -> Any:
    return lambda s: const


def _joint_scores(
    fits: dict[str, StateThresholds], test: list[Signals], grid: tuple[float, ...]
) -> dict[str, dict[str, FloatArray]]:
    """Per candidate and margin, over the logs ``test``: held-out false-alarm time [s] per
    joint (``false_alarm_s``, ``(len(grid), n)``) and of any joint (``any_false_alarm_s``,
    ``(len(grid),)``: the all-joint model's, as :func:`false_alarm_time` counts it), and the
    time-integrated level [N·m·s] per joint (``level_nm_s``). The level at margin ``m`` is
    ``band + m · envelope``, both read off the levels at margins 1 and 2."""
    out = {}
    for name, th in fits.items():
        fa = np.zeros((len(grid), th.n))
        any_fa = np.zeros(len(grid))
        area = np.zeros((len(grid), th.n))
        for run in test:
            one, two = run.levels(th.with_margin(1.0)), run.levels(th.with_margin(2.0))
            env, band = two - one, 2.0 * one - two
            dt = np.append(np.diff(run.t), 0.0)
            for k, m in enumerate(grid):
                level = band + m * env
                over = np.abs(run.r) > level
                fa[k] += dt @ over
                any_fa[k] += float(np.sum(dt[over.any(axis=1)]))
                area[k] += dt @ level
        out[name] = {"false_alarm_s": fa, "any_false_alarm_s": any_fa, "level_nm_s": area}
    return out


def choose_per_joint(
    scores: dict[str, dict[str, FloatArray]], duration: float, grid: tuple[float, ...]
) -> list[dict[str, Any]]:
    """Per joint, the model and margin kept (module docstring), with every candidate's
    held-out figures at its own margin: ``margin`` (None: no clean one on the grid),
    ``false_alarm_s``, ``mean_level_nm``."""
    n = next(iter(scores.values()))["false_alarm_s"].shape[1]
    out = []
    for i in range(n):
        figures = {}
        for name, sc in scores.items():
            fa, level = sc["false_alarm_s"][:, i], sc["level_nm_s"][:, i] / duration
            clean = np.flatnonzero(fa == 0.0)
            k = int(clean[0]) if clean.size else int(np.argmin(fa))
            figures[name] = {
                "margin": grid[k] if clean.size else None,
                "at_margin": grid[k],
                "false_alarm_s": round(float(fa[k]), 4),
                "mean_level_nm": round(float(level[k]), 4),
            }
        best = min(
            figures,
            key=lambda m: (figures[m]["false_alarm_s"], figures[m]["mean_level_nm"]),
        )
        out.append({"joint": i + 1, "model": best, "margin": figures[best]["at_margin"],
                    "candidates": figures})  # fmt: skip
    return out


def cross_validate(
    cfg: RobotFile,
    model: PinocchioModel,
    runs: list[Signals],
    contact: list[Signals],
    kind: str,
    meta: dict[str, dict[str, str]] | None = None,
    settings: CalibrationSettings | None = None,
    labels: dict[str, list[Label]] | None = None,
    grid: tuple[float, ...] = GRID,
) -> dict[str, Any]:
    """Per fold and margin: held-out false-alarm time [s] and contact-log detections, for the
    state-dependent thresholds and the constant baseline; the margin each model needs for no
    held-out false alarm, and their detections there; per joint, every candidate model's
    held-out figures and the one kept (``per_joint``), and the thresholds composed of them
    (``thresholds``, fitted on all the logs; module docstring)."""
    settings = settings or CalibrationSettings()
    blocks = len(runs) == 1 and kind == "file"
    if blocks:
        runs = time_blocks(runs[0])
    groups = folds(runs, kind, meta)
    state_name = "state" if settings.load_term else "state_no_load"
    per_fold = []
    fa: dict[str, dict[float, float]] = {"state": dict.fromkeys(grid, 0.0)}
    fa["constant"] = dict.fromkeys(grid, 0.0)
    totals: dict[str, dict[str, FloatArray]] = {}
    duration = 0.0
    for name, held in groups.items():
        train = [r for k, r in enumerate(runs) if k not in held]
        test = [runs[k] for k in held]
        try:
            fits = candidates(cfg, model, train, settings)
        except LogError as e:
            if not blocks:
                raise
            raise LogError(
                f"one calibration log makes {BLOCKS} folds, blocks of time, each fitted on the"
                f" other {BLOCKS - 1}: {e}; record a longer log, or give --margin"
            ) from None
        scores = _joint_scores(fits, test, grid)
        state_fa, const_fa = (scores[k]["any_false_alarm_s"] for k in (state_name, "constant"))
        rows = [
            {"margin": m, "false_alarm_s_state": float(a), "false_alarm_s_constant": float(c)}
            for m, a, c in zip(grid, state_fa, const_fa, strict=True)
        ]
        for row in rows:
            fa["state"][row["margin"]] += row["false_alarm_s_state"]
            fa["constant"][row["margin"]] += row["false_alarm_s_constant"]
        for cand, sc in scores.items():
            acc = totals.setdefault(cand, {k: np.zeros_like(v) for k, v in sc.items()})
            for k, v in sc.items():
                acc[k] += v
        duration += sum(float(s.t[-1] - s.t[0]) for s in test)
        per_fold.append(
            {
                "fold": name,
                "held_out": [s.name for s in test],
                "trained_on": [s.name for s in train],
                "margins": rows,
            }
        )
    per_joint = choose_per_joint(totals, duration, grid)
    full_fits = candidates(cfg, model, runs, settings)
    chosen_th = compose(
        full_fits, [j["model"] for j in per_joint], [j["margin"] for j in per_joint]
    )
    chosen: dict[str, Any] = {}
    full = full_fits[state_name]
    for model_name in ("state", "constant"):
        clean = [m for m in grid if fa[model_name][m] == 0.0]
        chosen_m = clean[0] if clean else None
        entry: dict[str, Any] = {"margin": chosen_m}
        if chosen_m is not None and contact:
            m = chosen_m
            level_of = (
                _state_levels(full.with_margin(m))
                if model_name == "state"
                else (_constant_levels(constant_thresholds(runs, m)))
            )
            entry.update(_detections(contact, level_of, settings.collision_factor, labels))
        chosen[model_name] = entry
    per_joint_entry: dict[str, Any] = {
        "models": list(chosen_th.models),
        "margins": list(chosen_th.margins),
        "held_out_false_alarm_s": sum(
            j["candidates"][j["model"]]["false_alarm_s"] for j in per_joint
        ),
    }
    if contact:
        per_joint_entry.update(
            _detections(contact, _state_levels(chosen_th), settings.collision_factor, labels)
        )
    chosen["per_joint"] = per_joint_entry
    return {
        "folds_by": f"{BLOCKS} blocks of time" if blocks else kind,
        "folds": len(groups),
        "grid": list(grid),
        "per_fold": per_fold,
        "held_out_false_alarm_s": {
            k: {str(m): round(v, 4) for m, v in d.items()} for k, d in fa.items()
        },
        "at_zero_held_out_false_alarm": chosen,
        "per_joint": per_joint,
        "thresholds": chosen_th,
    }
