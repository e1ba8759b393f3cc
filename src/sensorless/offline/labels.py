"""Scoring detections against labelled contacts (``--labels LABELS.csv``).

A labels file is CSV with the header ``file,start_s,end_s``: one row per contact, ``file`` the
log's file name (no folder), times [s] from the log's first sample, as events have them.

An event *detects* a label when it starts within the label widened by ``tolerance`` on
both sides (:data:`TOLERANCE`: hand labels are set to a fraction of a second, and a residual
filtered at ``1/K`` lags the contact by about that); its *delay* is the event's start minus
the label's. An event that detects no label is a *false alarm*; the false-alarm rate is per
minute of contact-free time, the log's duration less the widened labels.
"""

from __future__ import annotations

import csv
import io
import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sensorless.config import ConfigError, read_text

TOLERANCE = 0.5  # s


@dataclass(frozen=True)
class Label:
    """A labelled contact of one log: ``start_s``, ``end_s`` [s] from its first sample."""

    start_s: float
    end_s: float


def read_labels(path: str | Path) -> dict[str, list[Label]]:
    """``file name → labels`` (in time order); errors name the file and row."""
    path = Path(path)
    text = read_text(path, ConfigError, compressed_ok=True)
    rows = list(csv.reader(io.StringIO(text)))
    if not rows or [c.strip() for c in rows[0]] != ["file", "start_s", "end_s"]:
        raise ConfigError(f"{path.name}: the first row must be the header file,start_s,end_s")
    out: dict[str, list[Label]] = {}
    for i, row in enumerate(rows[1:], start=2):
        if not row or not "".join(row).strip():
            continue
        if len(row) != 3:
            raise ConfigError(f"{path.name}: row {i} has {len(row)} fields, expected 3")
        name, a, b = (c.strip() for c in row)
        try:
            start, end = float(a), float(b)
        except ValueError:
            raise ConfigError(f"{path.name}: row {i}: start_s, end_s must be numbers") from None
        if not (math.isfinite(start) and math.isfinite(end) and 0 <= start <= end):
            raise ConfigError(
                f"{path.name}: row {i}: need 0 <= start_s <= end_s, got {start}, {end}"
            )
        if not name or Path(name).name != name:
            raise ConfigError(f"{path.name}: row {i}: file must be a file name, got {name!r}")
        out.setdefault(name, []).append(Label(start, end))
    for name, labels in out.items():
        labels.sort(key=lambda lb: lb.start_s)
        for a_, b_ in itertools.pairwise(labels):
            if b_.start_s <= a_.end_s:
                raise ConfigError(f"{path.name}: labels of {name} overlap at {b_.start_s} s")
    return out


def check_labels(labels: dict[str, list[Label]], name: str, logs: dict[str, float]) -> None:
    """Labels must be for the ``logs`` they score (``file name → duration`` [s]): a file
    that names none of them, or a label beyond its log's end, is a :class:`ConfigError`
    (either would score every event as a false alarm, or a label as missed)."""
    if labels and logs and not set(labels) & set(logs):
        raise ConfigError(
            f"{name}: names none of the logs it would score ({', '.join(sorted(logs))}), only"
            f" {', '.join(sorted(labels)[:3])}: the file column must be the logs' file names"
        )
    for log, duration in logs.items():
        for lb in labels.get(log, []):
            if lb.end_s > duration:
                raise ConfigError(
                    f"{name}: the label of {log} at {lb.start_s:g}–{lb.end_s:g} s lies beyond"
                    f" the log's end ({duration:.3f} s): times are from its first sample"
                )


def score(
    events: list[dict[str, Any]],
    labels: list[Label],
    duration_s: float,
    tolerance: float = TOLERANCE,
    collisions_only: bool = False,
) -> dict[str, Any]:
    """Detections of one log against its labels (module docstring). ``events`` as
    :func:`~sensorless.offline.analysis.find_events` gives them; ``collisions_only``: count
    only events that crossed the collision (upper) level, as a monitor's latch."""
    starts = [float(e["start_s"]) for e in events if e["collision"] or not collisions_only]
    used = [False] * len(starts)
    delays: list[float] = []
    missed: list[float] = []
    for lb in labels:
        hit = [
            k for k, s in enumerate(starts) if lb.start_s - tolerance <= s <= lb.end_s + tolerance
        ]
        for k in hit:
            used[k] = True
        if hit:
            delays.append(starts[hit[0]] - lb.start_s)
        else:
            missed.append(lb.start_s)
    covered, reach = 0.0, -math.inf  # widened windows, merged where they overlap
    for lb in labels:  # in time order (read_labels sorts them)
        a, b = max(0.0, lb.start_s - tolerance, reach), min(duration_s, lb.end_s + tolerance)
        covered += max(0.0, b - a)
        reach = max(reach, b)
    free_min = max(duration_s - covered, 0.0) / 60.0
    false_alarms = used.count(False)
    d = np.asarray(delays)
    return {
        "labels": len(labels),
        "detected": len(labels) - len(missed),
        "missed_label_starts_s": [round(t, 4) for t in missed],
        "false_alarms": false_alarms,
        "contact_free_min": round(free_min, 4),
        "false_alarms_per_min": round(false_alarms / free_min, 4) if free_min > 0 else None,
        "delay_s": {
            "p50": round(float(np.percentile(d, 50)), 4),
            "p90": round(float(np.percentile(d, 90)), 4),
            "max": round(float(d.max()), 4),
        }
        if d.size
        else None,
        "tolerance_s": tolerance,
        "level": "collision" if collisions_only else "contact",
    }


def combine(scores: list[dict[str, Any]]) -> dict[str, Any]:
    """Totals over several logs' :func:`score` results (delays not pooled: per log)."""
    labels = sum(s["labels"] for s in scores)
    detected = sum(s["detected"] for s in scores)
    fa = sum(s["false_alarms"] for s in scores)
    free = sum(s["contact_free_min"] for s in scores)
    return {
        "labels": labels,
        "detected": detected,
        "detection_rate": round(detected / labels, 4) if labels else None,
        "false_alarms": fa,
        "contact_free_min": round(free, 4),
        "false_alarms_per_min": round(fa / free, 4) if free > 0 else None,
    }
