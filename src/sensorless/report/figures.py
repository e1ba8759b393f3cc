"""Figures equivalent to the paper's Figs. 2–9, written as PNG files."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from sensorless.core.planar2r import Planar2R
from sensorless.report.files import save_figures
from sensorless.sim.runner import RunResult
from sensorless.sim.scenario import Scenario


def _phase_lines(ax: plt.Axes, result: RunResult) -> None:
    for t in (result.detection_time, result.switch_time):
        if t is not None:
            ax.axvline(t, color="k", linestyle="-.", linewidth=0.8)


def _timeplot(result: RunResult, ylabel: str, title: str) -> tuple[Figure, plt.Axes]:
    fig, ax = plt.subplots(figsize=(7, 3.6), layout="constrained")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    _phase_lines(ax, result)
    return fig, ax


def stroboscopic(scenario: Scenario, result: RunResult, every: float = 0.25) -> Figure:
    """Fig. 2: the arm every ``every`` seconds, obstacles, contact points as stars."""
    L = result.log
    model = Planar2R(scenario.robot)
    fig, ax = plt.subplots(figsize=(6, 6), layout="constrained")
    for obs in scenario.obstacles:
        ax.add_patch(plt.Circle(obs.center, obs.radius, color="0.8", zorder=0))
    step = max(1, round(every / scenario.simulation.control_period))
    for k in range(0, L.t.size, step):
        pts = np.array([model.joint_position(L.q[k], j) for j in (1, 2, 3)])
        color = (
            "tab:blue" if L.phase[k] == 0 else ("tab:orange" if L.phase[k] == 1 else "tab:green")
        )
        ax.plot(pts[:, 0], pts[:, 1], "-o", color=color, markersize=2, linewidth=1, alpha=0.7)
        if L.contact_link[k]:
            ax.plot(*L.contact_point[k], "*", color="tab:red", markersize=8)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("Stroboscopic view (blue free, orange collision, green hybrid; * contact)")
    ax.grid(alpha=0.3)
    return fig


def write_figures(scenario: Scenario, result: RunResult, out: Path) -> list[Path]:
    """Write Figs. 2–9 into ``out``; returns the paths written."""
    L = result.log
    thr = scenario.detection.thresholds
    figs: dict[str, Figure] = {"fig2_stroboscopic.png": stroboscopic(scenario, result)}

    fig, ax = _timeplot(result, "r [N·m]", "Residuals (thresholds dashed)")
    for j in range(2):
        ax.plot(L.t, L.r[:, j], label=f"r{j + 1}")
        ax.plot(L.t, L.tau_c[:, j], ":", linewidth=0.8, label=f"true τc{j + 1}")
        ax.axhline(thr[j], color=f"C{j}", linestyle="--", linewidth=0.7)
        ax.axhline(-thr[j], color=f"C{j}", linestyle="--", linewidth=0.7)
    ax.legend(fontsize=8)
    figs["fig3_residuals.png"] = fig

    fig, ax = _timeplot(result, "q̇ [rad/s]", "Joint velocities (measured; true dotted)")
    for j in range(2):
        ax.plot(L.t, L.qd_meas[:, j], label=f"q̇{j + 1} measured")
        ax.plot(L.t, L.qd[:, j], ":", color="k", linewidth=0.7)
    ax.legend(fontsize=8)
    figs["fig4_joint_velocities.png"] = fig

    fig, ax = _timeplot(result, "f [N·m]", "f = ‖r‖ (solid) and f_d (dashed)")
    ax.plot(L.t, L.f, label="f")
    ax.plot(L.t, L.f_d, "r--", label="f_d")
    ax.legend(fontsize=8)
    figs["fig5_force_norm.png"] = fig

    fig, ax = _timeplot(result, "s [rad/s]", "s (solid) and s_d (dashed)")
    ax.plot(L.t, L.s, label="s")
    ax.plot(L.t, L.s_d, "r--", label="s_d")
    ax.legend(fontsize=8)
    figs["fig6_s.png"] = fig

    fig, ax = _timeplot(result, "F_n [N]", "Cartesian normal contact force (plant truth)")
    ax.plot(L.t, L.normal_force)
    figs["fig7_normal_force.png"] = fig

    fig, ax = _timeplot(result, "angle [deg]", "Contact point angle on the obstacle contour")
    ax.plot(L.t, np.degrees(L.contact_angle))
    figs["fig8_contact_angle.png"] = fig

    fig, ax = _timeplot(result, "τ [N·m]", "Control torques")
    for j in range(2):
        ax.plot(L.t, L.tau[:, j], label=f"τ{j + 1}")
    ax.legend(fontsize=8)
    figs["fig9_torques.png"] = fig

    return save_figures(figs, out)
