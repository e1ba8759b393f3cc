"""What a study found: detection, false alarms, isolation, sensitivity and the ROC, from its
``results.parquet`` alone (one row per run, :mod:`sensorless.study`), as tables, figures
(PNG and SVG) and one self-contained ``report.html``.

Definitions (every truth is the plant's: MuJoCo's or the RK4 plant's contact):

* a *contact run* touched (``contact_onset_s``); it is *detected* when the collision latched
  between the onset and ``delay_window`` after it, *late* after that, *missed* never, and
  *alarmed before contact* when a false alarm latched before the onset;
* *false alarm*: some ``|r_i|`` over its contact level in armed free motion
  (``false_alarms > 0``), over every run that had free motion;
* isolation: eq. (8) (``isolated_link``), location-based (``isolated_link_location``, the
  best fit of ``r`` over every link's surface, where the contact held quasi-static) and the
  two combined (``isolated_link_combined``), each against ``true_link``, over the detected
  and late runs;
* sensitivity map: per true link and direction of the contact force on the robot (its
  largest world component, ``±x``, ``±y``, ``±z``), the smallest contact force at which a
  detection latched and the largest contact force that went undetected (a missed run's
  peak, a late run's largest force before its latch);
* ROC over the latch threshold ``θ`` (each run's latch level ``θ_run``, its largest
  per-joint value, scaled by ``θ / θ_run``; the grid: 20 a decade about the group's median
  ``θ_run``), from the stored residual peaks and crossing staircases
  (:mod:`sensorless.report.sensitivity`), no run repeated: false-alarm rate
  ``P(peak_free θ_run > θ)``; detection rate ``P(no false alarm at θ and the first crossing
  of θ within delay_window of the onset)``; the median delay of the crossings; ``exact`` —
  the share of contact runs whose stored residual was still the unreacted one when it
  crossed ``θ`` (above, the arm had already braked: the detection rate is then a lower
  bound). The knee is the smallest ``θ`` whose false-alarm rate is at most
  ``false_alarm_target``.
"""

from __future__ import annotations

import itertools
import math
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from sensorless.config import ConfigError
from sensorless.report.sensitivity import first_crossing

if TYPE_CHECKING:
    pass

Row = dict[str, Any]
Table = list[dict[str, Any]]
DIRECTIONS = ("+x", "-x", "+y", "-y", "+z", "-z")
# the ROC's thresholds, as scales of the group's reference: 20 a decade from 0.05 to 50, with
# 1 (the reference itself), 0.1 and 10 exactly on the grid
LEVEL_SCALES = tuple(float(10.0 ** (k / 20)) for k in range(-26, 35))
POINT_KEYS = ("threshold_nm", "false_alarm_rate", "detection_rate", "median_delay_ms")


@dataclass(frozen=True)
class AnalysisConfig:
    """``[analysis]`` of a study file (module docstring): ``roc_by`` — varied keys, one ROC
    curve per combination of their values (default: the grid keys); ``false_alarm_by`` —
    varied keys the false-alarm rate is shown against (default: every numeric varied key);
    ``speed_bins`` — approach-speed bin edges [m/s]; ``delay_window`` [s];
    ``false_alarm_target`` — the knee's rate; ``mark_threshold`` [N·m] — a threshold whose
    ROC point the report states (0: none)."""

    roc_by: tuple[str, ...] | None = None
    false_alarm_by: tuple[str, ...] | None = None
    speed_bins: tuple[float, ...] = (0.0, 0.2, 0.4, 0.6, 0.8, 1.2)
    delay_window: float = 0.05
    false_alarm_target: float = 0.01
    mark_threshold: float = 0.0


def analysis_config(table: dict[str, Any], varied: Sequence[str]) -> AnalysisConfig:
    """Validate ``[analysis]`` against the study's ``varied`` keys; errors name the key."""
    allowed = AnalysisConfig.__dataclass_fields__
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise ConfigError(f"unknown key analysis.{unknown[0]} (allowed: {', '.join(allowed)})")
    kw: dict[str, Any] = {}
    for key in ("roc_by", "false_alarm_by"):
        if key in table:
            keys = table[key]
            if not isinstance(keys, list) or not all(isinstance(k, str) for k in keys):
                raise ConfigError(f"analysis.{key} must be a list of varied keys")
            for k in keys:
                if k not in varied:
                    raise ConfigError(
                        f"analysis.{key}: {k!r} is not varied by the study (varied: {list(varied)})"
                    )
            kw[key] = tuple(keys)
    if "speed_bins" in table:
        edges = table["speed_bins"]
        ok = (
            isinstance(edges, list)
            and len(edges) >= 2
            and all(isinstance(e, int | float) and not isinstance(e, bool) for e in edges)
        )
        if not ok or any(b <= a for a, b in itertools.pairwise(edges)) or edges[0] < 0:
            raise ConfigError(
                f"analysis.speed_bins must be >= 2 increasing speeds >= 0 [m/s], got {edges!r}"
            )
        kw["speed_bins"] = tuple(float(e) for e in edges)
    rules = {  # key: (lowest, highest, whether the lowest is allowed)
        "delay_window": (0.0, math.inf, False),
        "false_alarm_target": (0.0, 1.0, True),
        "mark_threshold": (0.0, math.inf, True),
    }
    for key, (lo, hi, closed) in rules.items():
        if key in table:
            v = table[key]
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ConfigError(f"analysis.{key} must be a number, got {v!r}")
            if not (lo <= v if closed else lo < v) or not v < hi:
                span = f"{'[' if closed else '('}{lo:g}, {hi:g})"
                raise ConfigError(f"analysis.{key} must be in {span}, got {v!r}")
            kw[key] = float(v)
    return AnalysisConfig(**kw)


# -- the status of a run -----------------------------------------------------------------


def contact_runs(rows: Iterable[Row]) -> list[Row]:
    """Rows without error whose plant touched."""
    return [r for r in rows if r.get("error") is None and r.get("contact_onset_s") is not None]


def status(row: Row, window: float) -> str:
    """``detected``, ``late``, ``missed`` or ``alarmed before contact`` (module docstring)."""
    det, onset = row.get("detection_s"), row["contact_onset_s"]
    if det is None:
        return "missed"
    if det < onset:
        return "alarmed before contact"
    return "detected" if det - onset <= window + 1e-9 else "late"


def _pct(values: Sequence[float], q: float) -> float | None:
    return float(np.percentile(values, q)) if len(values) else None


def _latched(rows: list[Row], window: float) -> tuple[list[str], list[float]]:
    """Each contact run's status, and the delays [ms] of those that latched after the onset."""
    st = [status(r, window) for r in rows]
    delays = [1e3 * r["detection_delay_s"] for r, s in zip(rows, st, strict=True)
              if s in ("detected", "late")]  # fmt: skip
    return st, delays


def _delay_stats(rows: list[Row], window: float) -> dict[str, Any]:
    st, delays = _latched(rows, window)
    n = len(rows)
    return {
        "runs": n,
        "detected_pct": 100.0 * st.count("detected") / n if n else None,
        "late": st.count("late"),
        "missed": st.count("missed"),
        "alarmed_before_contact": st.count("alarmed before contact"),
        "delay_p50_ms": _pct(delays, 50),
        "delay_p90_ms": _pct(delays, 90),
        "delay_p99_ms": _pct(delays, 99),
        "delay_max_ms": max(delays) if delays else None,
    }


def detection_by_link(rows: list[Row], window: float) -> Table:
    """Detection rate and delay percentiles per true link."""
    by: dict[int, list[Row]] = defaultdict(list)
    for r in contact_runs(rows):
        by[int(r["true_link"])].append(r)
    return [{"link": k, **_delay_stats(v, window)} for k, v in sorted(by.items())]


def detection_by_speed(rows: list[Row], edges: Sequence[float], window: float) -> Table:
    """Detection rate and delay percentiles per approach-speed bin."""
    out = []
    runs = [r for r in contact_runs(rows) if r.get("approach_speed_mps") is not None]
    for lo, hi in itertools.pairwise(edges):
        sel = [r for r in runs if lo <= r["approach_speed_mps"] < hi]
        if sel:
            out.append({"speed_mps": f"{lo:g}–{hi:g}", **_delay_stats(sel, window)})
    below = [r for r in runs if r["approach_speed_mps"] < edges[0]]
    above = [r for r in runs if r["approach_speed_mps"] >= edges[-1]]
    for label, sel in ((f"< {edges[0]:g}", below), (f">= {edges[-1]:g}", above)):
        if sel:  # outside the bins: shown, not dropped
            out.append({"speed_mps": label, **_delay_stats(sel, window)})
    return out


# -- false alarms -----------------------------------------------------------------------


def _as_number(value: Any) -> float | None:
    """A varied value as a number: lists (per-joint keys) by their largest entry."""
    if isinstance(value, list):
        nums = [v for v in value if isinstance(v, int | float)]
        return float(max(nums)) if nums else None
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value)


def _bins(values: list[float], k: int = 4) -> list[tuple[float, float]]:
    u = sorted(set(values))
    if len(u) <= k:
        return [(v, v) for v in u]
    edges = np.quantile(values, np.linspace(0, 1, k + 1))
    return [(float(a), float(b)) for a, b in itertools.pairwise(edges) if b > a]


def false_alarms(rows: list[Row], keys: Sequence[str]) -> Table:
    """False-alarm rate overall, and in bins (quartiles, or each value) of every key."""
    ok = [
        r for r in rows if r.get("error") is None and r.get("residual_free_peak_ratio") is not None
    ]

    def line(label: str, value: str, sel: list[Row]) -> dict[str, Any]:
        peaks = [r["residual_free_peak_ratio"] for r in sel]
        return {
            "key": label,
            "values": value,
            "runs": len(sel),
            "false_alarm_pct": 100.0 * sum(r["false_alarms"] > 0 for r in sel) / len(sel),
            "free_peak_p50": _pct(peaks, 50),
            "free_peak_p99": _pct(peaks, 99),
        }

    out = [line("all runs", "", ok)] if ok else []
    for key in keys:
        col = f"param.{key}"
        pairs = [(v, r) for r in ok if (v := _as_number(r.get(col))) is not None]
        if not pairs:
            continue
        bins = _bins([v for v, _ in pairs])
        for i, (lo, hi) in enumerate(bins):
            last = i == len(bins) - 1
            sel = [
                r for v, r in pairs if (v == lo if lo == hi else lo <= v < hi or (last and v == hi))
            ]
            if sel:
                out.append(line(key, f"{lo:.4g}" if lo == hi else f"{lo:.4g}–{hi:.4g}", sel))
    return out


# -- isolation and sensitivity ----------------------------------------------------------


def isolation(rows: list[Row], window: float) -> Table:
    """Isolation accuracy per true link (detected and late runs): eq. (8), location,
    combined."""
    by: dict[int, list[Row]] = defaultdict(list)
    for r in contact_runs(rows):
        if status(r, window) in ("detected", "late"):
            by[int(r["true_link"])].append(r)
    out = []
    for link, sel in sorted(by.items()):
        line: dict[str, Any] = {"link": link, "runs": len(sel)}
        for key, name in (("isolated_link", "eq8"), ("isolated_link_location", "location"),
                          ("isolated_link_combined", "combined")):  # fmt: skip
            have = [r for r in sel if r.get(key) is not None]
            line[f"{name}_runs"] = len(have)
            line[f"{name}_correct_pct"] = (
                100.0 * sum(r[key] == link for r in have) / len(have) if have else None
            )
        out.append(line)
    return out


def direction_label(d: Sequence[float]) -> str:
    """``±x``, ``±y`` or ``±z``: the largest component of a unit vector."""
    i = int(np.argmax(np.abs(d)))
    return ("+" if d[i] >= 0 else "-") + "xyz"[i]


def sensitivity(rows: list[Row], window: float) -> Table:
    """Per true link and contact direction: smallest detected and largest undetected force."""
    by: dict[tuple[int, str], list[Row]] = defaultdict(list)
    for r in contact_runs(rows):
        if r.get("contact_direction"):
            by[(int(r["true_link"]), direction_label(r["contact_direction"]))].append(r)
    out = []
    # what went unnoticed: a missed run's peak, a late one's largest force before its latch
    unnoticed = {"missed": "peak_contact_force_n", "late": "contact_force_before_detection_n"}
    for (link, d), sel in sorted(by.items()):
        st = [status(r, window) for r in sel]
        det = [r["force_at_detection_n"] for r, s in zip(sel, st, strict=True)
               if s == "detected" and r.get("force_at_detection_n") is not None]  # fmt: skip
        miss = [float(r[unnoticed[s]]) for r, s in zip(sel, st, strict=True)
                if s in unnoticed and r.get(unnoticed[s]) is not None]  # fmt: skip
        out.append({
            "link": link, "direction": d, "runs": len(sel), "detected": len(det),
            "smallest_detected_n": min(det) if det else None,
            "largest_undetected_n": max(miss) if miss else None,
        })  # fmt: skip
    return out


# -- ROC --------------------------------------------------------------------------------


def _threshold(row: Row) -> float:
    """The run's latch level [N·m] (its largest per-joint value)."""
    return float(max(row["detection_threshold_nm"]))


def roc(rows: list[Row], window: float, levels: Sequence[float] | None = None) -> dict[str, Any]:
    """ROC over the absolute threshold for one group of runs (module docstring), at
    ``levels`` [N·m] (default: the grid about the group's median latch level)."""
    ok = [r for r in rows if r.get("error") is None]
    free = [r for r in ok if r.get("residual_free_peak_ratio") is not None]
    contact = [r for r in contact_runs(ok) if r.get("crossing_ratio") is not None]
    if levels is None:
        ref = float(np.median([_threshold(r) for r in ok])) if ok else math.nan
        levels = (ref * np.asarray(LEVEL_SCALES)).tolist()
    fpr, tpr, delay, exact = [], [], [], []
    for L in levels:
        fpr.append(float(np.mean([_alarmed(r, L) for r in free])) if free else math.nan)
        hits, delays, ex = [], [], []
        for r in contact:
            c = L / _threshold(r)
            d = (
                None
                if _alarmed(r, L)
                else first_crossing(r["crossing_ratio"], r["crossing_delay_s"], c)
            )  # an alarm before the contact is not its detection
            hits.append(d is not None and d <= window + 1e-9)
            if d is not None:
                delays.append(1e3 * d)
            up = r.get("roc_exact_below_scale")
            ex.append(up is None or c < up)
        tpr.append(float(np.mean(hits)) if hits else math.nan)
        delay.append(float(np.median(delays)) if delays else math.nan)
        exact.append(float(np.mean(ex)) if ex else math.nan)
    return {"threshold_nm": list(levels), "false_alarm_rate": fpr, "detection_rate": tpr,
            "median_delay_ms": delay, "exact": exact, "runs": len(ok),
            "contact_runs": len(contact)}  # fmt: skip


def _alarmed(row: Row, level: float) -> bool:
    """Whether the run's free motion crosses ``level`` [N·m]: a false alarm there."""
    peak = row.get("residual_free_peak_ratio")
    return peak is not None and peak * _threshold(row) > level


def knee(curve: dict[str, Any], target: float) -> dict[str, Any]:
    """The smallest threshold whose false-alarm rate is at most ``target``, and its point."""
    for i, f in enumerate(curve["false_alarm_rate"]):
        if f <= target:
            return {k: curve[k][i] for k in POINT_KEYS}
    return {}


def point_at(curve: dict[str, Any], level: float) -> dict[str, Any]:
    """The ROC point at the first stored threshold >= ``level``."""
    i = int(np.searchsorted(np.asarray(curve["threshold_nm"]), level * (1 - 1e-9)))
    i = min(i, len(curve["threshold_nm"]) - 1)
    return {k: curve[k][i] for k in POINT_KEYS}


def groups(rows: list[Row], keys: Sequence[str]) -> dict[str, list[Row]]:
    """Rows by the values of ``keys`` (label ``key=value, …``; all rows without keys)."""
    out: dict[str, list[Row]] = defaultdict(list)
    for r in rows:
        label = ", ".join(f"{k}={_short(r.get(f'param.{k}'))}" for k in keys) or "all runs"
        out[label].append(r)
    return dict(sorted(out.items()))


def _short(v: Any) -> str:
    if isinstance(v, list):
        return _short(v[0]) if len(set(map(str, v))) == 1 else "[" + ",".join(map(_short, v)) + "]"
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def measured(rows: list[Row], keys: Sequence[str], window: float) -> Table:
    """What the runs did at their own thresholds, per group and threshold: the points the
    stored-peak ROC must pass through."""
    out = []
    for label, sel in groups(rows, keys).items():
        by: dict[float, list[Row]] = defaultdict(list)
        for r in sel:
            if r.get("error") is None:
                by[_threshold(r)].append(r)
        for th, rs in sorted(by.items()):
            con = contact_runs(rs)
            st, delays = _latched(con, window)
            out.append({
                "group": label, "threshold_nm": th, "runs": len(rs),
                "false_alarm_rate": float(np.mean([r["false_alarms"] > 0 for r in rs])),
                "detection_rate": st.count("detected") / len(con) if con else None,
                "median_delay_ms": float(np.median(delays)) if delays else None,
            })  # fmt: skip
    return out


# -- the report -------------------------------------------------------------------------


@dataclass
class Report:
    """Every table and curve of a study's report (:func:`analyze`)."""

    name: str
    runs: int
    failed: int
    wall_s: float
    config: AnalysisConfig
    tables: dict[str, Table]
    curves: dict[str, dict[str, Any]]


def analyze(rows: list[Row], config: AnalysisConfig, varied: Sequence[str],
            grid: Sequence[str], name: str) -> Report:  # fmt: skip
    """The report of a study's rows."""
    w = config.delay_window
    numeric = [k for k in varied if any(_as_number(r.get(f"param.{k}")) is not None for r in rows)]
    fa_keys = config.false_alarm_by if config.false_alarm_by is not None else numeric
    roc_keys = config.roc_by if config.roc_by is not None else tuple(grid)
    curves = {label: roc(sel, w) for label, sel in groups(rows, roc_keys).items()}
    knees = []
    for label, c in curves.items():
        line: dict[str, Any] = {
            "group": label,
            "runs": c["runs"],
            "contact_runs": c["contact_runs"],
        }
        line.update({f"knee_{k}": v for k, v in knee(c, config.false_alarm_target).items()})
        if config.mark_threshold > 0:
            line.update({f"at_mark_{k}": v for k, v in point_at(c, config.mark_threshold).items()})
        knees.append(line)
    tables = {
        "detection_by_link": detection_by_link(rows, w),
        "detection_by_speed": detection_by_speed(rows, config.speed_bins, w),
        "false_alarms": false_alarms(rows, fa_keys),
        "isolation": isolation(rows, w),
        "sensitivity": sensitivity(rows, w),
        "roc_knee": knees,
        "measured_at_run_threshold": measured(rows, roc_keys, w),
    }
    return Report(
        name=name,
        runs=len(rows),
        failed=sum(r.get("error") is not None for r in rows),
        wall_s=float(sum(r.get("wall_s") or 0.0 for r in rows)),
        config=config,
        tables=tables,
        curves=curves,
    )
