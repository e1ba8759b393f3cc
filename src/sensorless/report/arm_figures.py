"""Figures of a URDF-arm run: residuals against eq. (7) of MuJoCo's contact torque, torques,
and, when the hybrid law ran, ``f`` and ``s`` against their references."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from sensorless.report.files import save_figures
from sensorless.sim.arm_runner import ArmRunResult
from sensorless.sim.arm_scenario import ArmScenario


def write_arm_figures(scenario: ArmScenario, result: ArmRunResult, out: Path) -> list[Path]:
    """Write ``residuals.png``, ``torques.png`` and (hybrid runs) ``hybrid.png`` to ``out``."""
    L = result.log
    n = L.r.shape[1]
    figs = {}
    fig, axes = plt.subplots(n, 1, figsize=(8, 1.3 * n + 1), sharex=True, layout="constrained")
    for j, ax in enumerate(axes):
        ax.plot(L.t, L.r[:, j], label="residual r")
        ax.plot(L.t, L.r_ref[:, j], "--", label="eq. (7) of MuJoCo τ_c")
        thr = scenario.detection.thresholds[j]
        ax.axhline(thr, color="r", linewidth=0.6)
        ax.axhline(-thr, color="r", linewidth=0.6)
        ax.set_ylabel(f"r{j + 1} [N·m]")
        for t in (result.detection_time, result.switch_time):
            if t is not None:
                ax.axvline(t, color="k", linestyle="-.", linewidth=0.8)
    axes[0].legend(fontsize=7, loc="upper left")
    axes[0].set_title(f"{scenario.name}: residuals, thresholds (red), detection/switch (dash-dot)")
    axes[-1].set_xlabel("t [s]")
    figs["residuals.png"] = fig

    fig, ax = plt.subplots(figsize=(8, 3.6), layout="constrained")
    for j in range(n):
        ax.plot(L.t, L.tau[:, j], label=f"τ{j + 1}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("τ [N·m]")
    ax.set_title("Commanded joint torques")
    ax.legend(fontsize=7, ncol=n)
    figs["torques.png"] = fig

    if result.switch_time is not None:
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 5), sharex=True, layout="constrained")
        a1.plot(L.t, L.f, label="f = ‖r‖")
        a1.plot(L.t, L.f_d, "--", label="f_d")
        a1.plot(L.t, np.linalg.norm(L.tau_c, axis=1), ":", label="‖τ_c‖ (MuJoCo)")
        a1.set_ylabel("[N·m]")
        a1.legend(fontsize=8)
        a2.plot(L.t, L.s, label="s")
        a2.plot(L.t, L.s_d, "--", label="s_d")
        a2.set_ylabel("[rad/s]")
        a2.set_xlabel("t [s]")
        a2.legend(fontsize=8)
        a1.set_title("n-joint hybrid force/motion control")
        figs["hybrid.png"] = fig
    return save_figures(figs, out)
