"""Figures of the offline analysis: residuals with their thresholds and the events shaded,
joint torques, and the calibration's ROC."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from sensorless.core.model import FloatArray
from sensorless.files import save_figures


def analysis_figures(
    t: FloatArray,
    r: FloatArray,
    level: FloatArray,
    collision_factor: float,
    tau: FloatArray,
    events: list[dict[str, Any]],
    title: str,
    out: Path,
) -> list[Path]:
    """``residuals.png`` (per joint: r, ± lower and upper levels, events shaded) and
    ``torques.png``; arrays ``(N, n)`` [N·m] over ``t`` (N,) [s]."""
    n = r.shape[1]
    fig = Figure(figsize=(9, 1.4 * n + 1), layout="constrained")
    axes = fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0]
    for j, ax in enumerate(axes):
        ax.plot(t, r[:, j], linewidth=0.8, label="residual")
        ax.plot(t, level[:, j], "r", linewidth=0.6, label="contact level")
        ax.plot(t, -level[:, j], "r", linewidth=0.6)
        ax.plot(t, collision_factor * level[:, j], "m--", linewidth=0.6, label="collision level")
        ax.plot(t, -collision_factor * level[:, j], "m--", linewidth=0.6)
        for e in events:
            ax.axvspan(e["start_s"], e["end_s"], color="orange", alpha=0.25)
        lim = 1.2 * max(float(np.nanmax(np.abs(r[:, j]))), float(np.max(level[:, j])), 1e-3)
        ax.set_ylim(-lim, lim)
        ax.set_ylabel(f"r{j + 1} [N·m]")
    axes[0].legend(fontsize=7, ncol=3, loc="upper right")
    axes[0].set_title(f"{title}: residuals, thresholds, events (shaded)")
    axes[-1].set_xlabel("t [s] from the first sample")
    figs = {"residuals.png": fig}
    fig = Figure(figsize=(9, 3.6), layout="constrained")
    ax = fig.subplots()
    for j in range(n):
        ax.plot(t, tau[:, j], linewidth=0.8, label=f"τ{j + 1}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("τ [N·m]")
    ax.set_title("Joint torques (drive gain × motor current)")
    ax.legend(fontsize=7, ncol=n)
    figs["torques.png"] = fig
    return save_figures(figs, out)


def roc_figure(rows: list[dict[str, float]], out: Path) -> list[Path]:
    """``roc.png``: held-out false-alarm time against the margin, state-dependent against
    constant thresholds, and (if given) the events found in logs with contacts."""
    m = [row["margin"] for row in rows]
    fig = Figure(figsize=(7, 4), layout="constrained")
    ax = fig.subplots()
    ax.plot(m, [row["false_alarm_s_state"] for row in rows], "o-", label="state-dependent")
    ax.plot(m, [row["false_alarm_s_constant"] for row in rows], "s--", label="constant per joint")
    ax.set_xlabel("margin m")
    ax.set_ylabel("false-alarm time on held-out logs [s]")
    ax.grid(alpha=0.3)
    if "events_state" in rows[0]:
        ax2 = ax.twinx()
        ax2.plot(
            m, [row["events_state"] for row in rows], "g^:", label="events in contact logs (state)"
        )
        ax2.plot(m, [row["events_constant"] for row in rows], "kv:", label="events (constant)")
        ax2.set_ylabel("events found in the contact logs")
        ax2.legend(fontsize=7, loc="center right")
    ax.legend(fontsize=8, loc="upper right")
    ax.set_title("Calibration ROC")
    return save_figures({"roc.png": fig}, out)


def prediction_figure(
    name: str, t: FloatArray, tau: FloatArray, identified: FloatArray, input_model: FloatArray,
    out: Path, seconds: float = 20.0,
) -> list[Path]:  # fmt: skip
    """``holdout.png``: per joint, the measured torque of a held-out log ``name`` against what
    the identified model and the input model predict, arrays ``(N, n)`` [N·m] over ``t``
    (N,) [s], its first ``seconds``."""
    n = tau.shape[1]
    k = t - t[0] <= seconds
    fig = Figure(figsize=(9, 1.4 * n + 1), layout="constrained")
    axes = fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0]
    for j, ax in enumerate(axes):
        ax.plot(t[k], tau[k, j], "k", linewidth=1.0, label="measured")
        ax.plot(t[k], identified[k, j], "tab:blue", linewidth=0.8, label="identified")
        ax.plot(t[k], input_model[k, j], "tab:red", linewidth=0.8, linestyle="--",
                label="input model")  # fmt: skip
        ax.set_ylabel(f"τ{j + 1} [N·m]")
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncol=3, fontsize=7)
    fig.suptitle(f"{name}: measured and predicted joint torques (held out)", fontsize=10)
    axes[-1].set_xlabel("t [s] from the first sample")
    return save_figures({"holdout.png": fig}, out)
