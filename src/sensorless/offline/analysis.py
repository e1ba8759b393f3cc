"""Offline collision analysis of recorded logs: events, the summary ``analyze`` writes, the ROC.

Data flow: log → :func:`~sensorless.offline.signals.signals` (read and checked once, torque
from drive gains × current, the batch residual of :mod:`sensorless.core.batch`) →
thresholds (:mod:`sensorless.offline.calibration`, read back by
:mod:`sensorless.offline.thresholds_file`) → events (:func:`find_events`, the monitor's own
tracker). Times are relative to each log's first sample.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from sensorless.core.events import MERGE_GAP, EventTracker
from sensorless.core.model import FloatArray
from sensorless.core.thresholds import StateThresholds
from sensorless.offline.calibration import constant_thresholds, false_alarm_time
from sensorless.offline.labels import Label, combine, score
from sensorless.offline.robot import RobotFile
from sensorless.offline.signals import GAP_STEPS, Signals, signals, time_gap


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
        "joint_models": list(th.models) or ["state"] * th.n,
        "joint_margins": th.joint_margins().tolist(),
        "collision_factor": th.collision_factor,
    }


MARGINS = (0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 2.5, 3.0)


def margin_sweep(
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
        state = th.with_margin(m)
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
    cfg: RobotFile, path: str | Path, friction: bool, identified: bool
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
