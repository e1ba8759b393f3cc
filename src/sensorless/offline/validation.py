"""Held-out validation of thresholds, built into ``calibrate``: by log, by day, by motion type.

Thresholds hugging the files they were fitted on are worth nothing on the next motion or
the next day. So the calibration logs are split into folds — one per log, per recording
day or per motion type (``--folds``, the day and motion of each log from ``--meta``) —; per
fold the thresholds are fitted on the other folds and scored on it: false-alarm time on its
contact-free logs, and contacts found in the contact logs (with labels: detected over
labelled, and false alarms per minute). Both models are scored the same way, the
state-dependent one and the constant baseline (``margin × max |r|`` per joint of the
training folds), at every margin of a grid. The margin chosen (``--margin auto``) is the
smallest of the grid with no held-out false alarm in any fold, for each model: the two are
then compared at equal (zero) held-out false-alarm time.
"""

from __future__ import annotations

import csv
import io
from dataclasses import replace
from pathlib import Path
from typing import Any

from sensorless.config import ConfigError, read_text
from sensorless.core.model import FloatArray
from sensorless.core.pinocchio_model import PinocchioModel
from sensorless.offline.analysis import find_events
from sensorless.offline.calibration import (
    CalibrationSettings,
    calibrate,
    constant_thresholds,
    false_alarm_time,
)
from sensorless.offline.labels import Label, combine, score
from sensorless.offline.robot import RobotFile
from sensorless.offline.signals import Signals

GRID = (1.0, 1.25, 1.5, 1.75, 2.0, 2.5, 3.0, 4.0)
FOLD_KINDS = ("file", "day", "motion")


def read_meta(path: str | Path) -> dict[str, dict[str, str]]:
    """``file name → {"day": …, "motion": …}`` from a CSV with the header
    ``file,day,motion``; errors name the row."""
    path = Path(path)
    rows = list(csv.reader(io.StringIO(read_text(path, ConfigError))))
    if not rows or [c.strip() for c in rows[0]] != ["file", "day", "motion"]:
        raise ConfigError(f"{path.name}: the first row must be the header file,day,motion")
    out: dict[str, dict[str, str]] = {}
    for i, row in enumerate(rows[1:], start=2):
        if not "".join(row).strip():
            continue
        if len(row) != 3 or not all(c.strip() for c in row):
            raise ConfigError(f"{path.name}: row {i}: expected file,day,motion, got {row}")
        name, day, motion = (c.strip() for c in row)
        if name in out:
            raise ConfigError(f"{path.name}: row {i}: {name} is listed twice")
        out[name] = {"day": day, "motion": motion}
    return out


def folds(
    runs: list[Signals], kind: str, meta: dict[str, dict[str, str]] | None
) -> dict[str, list[int]]:
    """Fold name → indices of ``runs`` in it (``kind`` of :data:`FOLD_KINDS`)."""
    if kind not in FOLD_KINDS:
        raise ConfigError(f"--folds must be one of {FOLD_KINDS}, got {kind!r}")
    out: dict[str, list[int]] = {}
    for k, run in enumerate(runs):
        name = run.log.path.name
        if kind == "file":
            key = name
        else:
            if meta is None or name not in meta:
                raise ConfigError(f"--folds {kind} needs --meta with a row for {name}")
            key = meta[name][kind]
        out.setdefault(key, []).append(k)
    if len(out) < 2:
        raise ConfigError(
            f"--folds {kind}: the calibration logs make {len(out)} fold(s); need >= 2 to hold"
            " one out"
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
    held-out false alarm, and their detections there (module docstring)."""
    settings = settings or CalibrationSettings()
    groups = folds(runs, kind, meta)
    per_fold = []
    fa: dict[str, dict[float, float]] = {"state": dict.fromkeys(grid, 0.0)}
    fa["constant"] = dict.fromkeys(grid, 0.0)
    for name, held in groups.items():
        train = [r for k, r in enumerate(runs) if k not in held]
        test = [runs[k] for k in held]
        base = calibrate(cfg, model, train, replace(settings, margin=1.0))
        rows = []
        for m in grid:
            state = replace(base, margin=m)
            const: FloatArray = constant_thresholds(train, m)
            row = {
                "margin": m,
                "false_alarm_s_state": sum(false_alarm_time(s, s.levels(state)) for s in test),
                "false_alarm_s_constant": sum(false_alarm_time(s, const) for s in test),
            }
            fa["state"][m] += row["false_alarm_s_state"]
            fa["constant"][m] += row["false_alarm_s_constant"]
            rows.append(row)
        per_fold.append(
            {
                "fold": name,
                "held_out": [s.log.path.name for s in test],
                "trained_on": [s.log.path.name for s in train],
                "margins": rows,
            }
        )
    chosen: dict[str, Any] = {}
    full = calibrate(cfg, model, runs, replace(settings, margin=1.0))
    for model_name in ("state", "constant"):
        clean = [m for m in grid if fa[model_name][m] == 0.0]
        chosen_m = clean[0] if clean else None
        entry: dict[str, Any] = {"margin": chosen_m}
        if chosen_m is not None and contact:
            m = chosen_m
            level_of = (
                _state_levels(replace(full, margin=m))
                if model_name == "state"
                else (_constant_levels(constant_thresholds(runs, m)))
            )
            entry.update(_detections(contact, level_of, settings.collision_factor, labels))
        chosen[model_name] = entry
    return {
        "folds_by": kind,
        "grid": list(grid),
        "per_fold": per_fold,
        "held_out_false_alarm_s": {
            k: {str(m): round(v, 4) for m, v in d.items()} for k, d in fa.items()
        },
        "at_zero_held_out_false_alarm": chosen,
    }
