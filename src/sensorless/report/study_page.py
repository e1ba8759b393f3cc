"""A study's report page: the figures of its tables and curves, and ``report.html`` (one
self-contained page, figures inlined) with ``report.json`` and ``figures/`` beside it, from
the tables :func:`sensorless.report.study_tables.analyze` computes."""

from __future__ import annotations

import base64
import html
import io
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from sensorless.report.study_tables import DIRECTIONS, AnalysisConfig, Report, Table, analyze, knee

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def figures(rep: Report) -> dict[str, Figure]:
    """The report's figures, by file stem."""
    from matplotlib.figure import Figure

    figs: dict[str, Figure] = {}
    fig = Figure(figsize=(10, 4), layout="constrained")
    a1, a2 = fig.subplots(1, 2)
    for label, c in rep.curves.items():
        (line,) = a1.plot(c["false_alarm_rate"], c["detection_rate"], marker=".", label=label)
        a2.semilogx(c["threshold_nm"], c["median_delay_ms"], color=line.get_color())
        a2.semilogx(c["threshold_nm"], np.asarray(c["false_alarm_rate"]) * 100, ":",
                    color=line.get_color())  # fmt: skip
        k = knee(c, rep.config.false_alarm_target)
        if k:
            a1.plot(k["false_alarm_rate"], k["detection_rate"], "o", mfc="none", ms=10,
                    color=line.get_color())  # fmt: skip
    for m in rep.tables["measured_at_run_threshold"]:
        if m["detection_rate"] is not None:
            a1.plot(m["false_alarm_rate"], m["detection_rate"], "kx", ms=6)
    if rep.config.mark_threshold > 0:
        a2.axvline(rep.config.mark_threshold, color="k", lw=0.8, ls="-.")
    a1.set(
        xlabel="false-alarm rate",
        ylabel=f"detected within {rep.config.delay_window * 1e3:g} ms",
        title="ROC over the threshold (○ knee, × runs at their own threshold)",
    )
    a1.legend(fontsize=7)
    a2.set(xlabel="threshold θ [N·m]", ylabel="median delay [ms] (—), false alarms [%] (⋯)",
           title="delay and false alarms against θ")  # fmt: skip
    figs["roc"] = fig

    links = rep.tables["detection_by_link"]
    if links:
        fig = Figure(figsize=(10, 3.6), layout="constrained")
        a1, a2 = fig.subplots(1, 2)
        x = [str(r["link"]) for r in links]
        a1.bar(x, [r["detected_pct"] or 0 for r in links])
        a1.set(xlabel="true link", ylabel="detected [%]", ylim=(0, 105),
               title=f"detection within {rep.config.delay_window * 1e3:g} ms")  # fmt: skip
        for key, mk in (("delay_p50_ms", "o"), ("delay_p90_ms", "s"), ("delay_p99_ms", "^")):
            a2.plot(x, [r[key] if r[key] is not None else np.nan for r in links], mk + "-",
                    label=key.split("_")[1])  # fmt: skip
        a2.set(xlabel="true link", ylabel="delay [ms]", title="detection delay percentiles")
        a2.legend(fontsize=7)
        figs["detection_by_link"] = fig

    sens = rep.tables["sensitivity"]
    if sens:
        ls = sorted({r["link"] for r in sens})
        grid = np.full((len(ls), len(DIRECTIONS)), np.nan)
        for r in sens:
            if r["smallest_detected_n"] is not None:
                grid[ls.index(r["link"]), DIRECTIONS.index(r["direction"])] = r[
                    "smallest_detected_n"
                ]
        fig = Figure(figsize=(6, 0.5 * len(ls) + 1.8), layout="constrained")
        ax = fig.subplots()
        im = ax.imshow(grid, cmap="viridis", aspect="auto")
        ax.set(xticks=range(len(DIRECTIONS)), xticklabels=DIRECTIONS, yticks=range(len(ls)),
               yticklabels=[f"link {k}" for k in ls], xlabel="contact force on the robot",
               title="smallest detected contact force [N] (blank: none)")  # fmt: skip
        for i in range(len(ls)):
            for j in range(len(DIRECTIONS)):
                if np.isfinite(grid[i, j]):
                    ax.text(j, i, f"{grid[i, j]:.3g}", ha="center", va="center", fontsize=7,
                            color="w")  # fmt: skip
        fig.colorbar(im, ax=ax)
        figs["sensitivity"] = fig

    fa = [r for r in rep.tables["false_alarms"] if r["key"] != "all runs"]
    if fa:
        keys = list(dict.fromkeys(r["key"] for r in fa))
        fig = Figure(figsize=(3.2 * len(keys) + 0.5, 3.4), layout="constrained")
        axes = np.atleast_1d(fig.subplots(1, len(keys)))
        for ax, key in zip(axes, keys, strict=True):
            sel = [r for r in fa if r["key"] == key]
            ax.bar([r["values"] for r in sel], [r["false_alarm_pct"] for r in sel])
            ax.set(title=key, ylabel="false alarms [%]", ylim=(0, 105))
            ax.tick_params(axis="x", labelrotation=30, labelsize=7)
        figs["false_alarms"] = fig
    return figs


def _cell(v: Any) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        return "–" if math.isnan(v) else f"{v:.4g}"
    return html.escape(str(v))


def table_html(table: Table) -> str:
    """An HTML table of rows (one column per key of the first row)."""
    if not table:
        return "<p>(no rows)</p>"
    cols = list(dict.fromkeys(k for r in table for k in r))
    head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
    body = "".join(
        "<tr>" + "".join(f"<td>{_cell(r.get(c))}</td>" for c in cols) + "</tr>" for r in table
    )
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


FIGURE_OF = {  # the figure shown under each table
    "roc_knee": "roc",
    "detection_by_link": "detection_by_link",
    "sensitivity": "sensitivity",
    "false_alarms": "false_alarms",
}
TITLES = {
    "detection_by_link": "Detection per true link",
    "detection_by_speed": "Detection per approach speed",
    "false_alarms": "False alarms in free motion (model error, sensing)",
    "isolation": "Isolation accuracy: eq. (8), contact location, combined",
    "sensitivity": "Sensitivity map: contact force per link and direction",
    "roc_knee": "ROC knee (smallest θ with false alarms ≤ target) and the marked θ",
    "measured_at_run_threshold": "What the runs did at their own thresholds",
}


def write_report(rep: Report, out: Path, figs: dict[str, Figure] | None = None) -> Path:
    """Figures (``out/figures/*.png`` and ``.svg``), ``out/report.json`` and the
    self-contained ``out/report.html`` (figures inlined as PNG data); its path. Each file is
    written under a temporary name and renamed whole."""
    from sensorless.files import write_file_atomic

    figs = figures(rep) if figs is None else figs
    fdir = out / "figures"
    fdir.mkdir(parents=True, exist_ok=True)
    inline = {}
    for stem, fig in figs.items():
        for ext in ("png", "svg"):
            tmp = fdir / f"{stem}.partial.{ext}"
            fig.savefig(tmp, dpi=110)
            tmp.replace(fdir / f"{stem}.{ext}")
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=110)
        inline[stem] = base64.b64encode(buf.getvalue()).decode("ascii")
    data = {"name": rep.name, "runs": rep.runs, "failed": rep.failed,
            "run_time_s": rep.wall_s, "analysis": rep.config.__dict__,
            "tables": rep.tables, "roc": rep.curves}  # fmt: skip
    write_file_atomic(out / "report.json", json.dumps(data, indent=1, default=_json) + "\n")
    parts = [
        f"<h1>Study {html.escape(rep.name)}</h1>",
        f"<p>{rep.runs} runs, {rep.failed} failed; {rep.wall_s:.1f} s of run time in all"
        f" (summed over workers). Detected = latched within"
        f" {rep.config.delay_window * 1e3:g} ms of the plant's contact onset.</p>",
    ]
    for key, title in TITLES.items():
        parts.append(f"<h2>{html.escape(title)}</h2>")
        parts.append(table_html(rep.tables[key]))
        shown = FIGURE_OF.get(key)
        if shown is not None and shown in inline:
            parts.append(f'<img alt="{shown}" src="data:image/png;base64,{inline[shown]}">')
    page = (
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
        f"<title>Study {html.escape(rep.name)}</title><style>{CSS}</style></head><body>"
        + "\n".join(parts)
        + "</body></html>\n"
    )
    write_file_atomic(out / "report.html", page)
    return out / "report.html"


def _json(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, tuple):
        return list(v)
    return float(v)


CSS = (
    "body{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}"
    "table{border-collapse:collapse;font-size:12px;margin:0.5em 0 1em}"
    "th,td{border:1px solid #bbb;padding:2px 6px;text-align:right}"
    "th{background:#eee}img{max-width:100%;display:block;margin:0.5em 0 1.5em}"
)


def report_study(results: Path, config: AnalysisConfig, varied: Sequence[str],
                 grid: Sequence[str], name: str) -> Path:  # fmt: skip
    """Read ``results`` (``results.parquet``), write the report beside it; the HTML path."""
    import pyarrow.parquet as pq

    rows = pq.read_table(results).to_pylist()
    return write_report(analyze(rows, config, varied, grid, name), results.parent)
