"""One figure set for every run, plus the paper's extra figures where the plant provides
their data (planar arm: stroboscopic view, Fig. 2, and contact angle, Fig. 8).

Built with matplotlib's object-oriented API (``Figure``, no pyplot, no backend forced):
importing this module changes nothing in the user's matplotlib session.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from sensorless.core.planar2r import Planar2R
from sensorless.core.supervisor import Phase
from sensorless.files import save_figures
from sensorless.report.paper import PAPER, contact_angle_deg, run_excursion_bounds
from sensorless.sim.obstacles import CircleObstacle
from sensorless.sim.runner import RunResult
from sensorless.sim.scenario import Scenario


def _events(ax: Axes, result: RunResult, label: bool = True) -> None:
    for t, name in ((result.detection_time, "collision"), (result.switch_time, "hybrid")):
        if t is not None:
            ax.axvline(t, color="k", linestyle="-.", linewidth=0.8)
            if label:
                ax.annotate(
                    f"{name} {t:.3f} s",
                    (t, 1.0),
                    xycoords=("data", "axes fraction"),
                    xytext=(2, -2),
                    textcoords="offset points",
                    fontsize=7,
                    va="top",
                )


def _timeplot(result: RunResult, ylabel: str, title: str) -> tuple[Figure, Axes]:
    fig = Figure(figsize=(7, 3.6), layout="constrained")
    ax = fig.subplots()
    ax.set_xlabel("t [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    _events(ax, result)
    return fig, ax


def residual_figure(scenario: Scenario, result: RunResult) -> Figure:
    """Per joint: residual, eq. (7) of the plant's contact torque, contact level."""
    L = result.log
    n = L.r.shape[1]
    fig = Figure(figsize=(8, 1.3 * n + 1.2), layout="constrained")
    axes = fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0]
    factor = scenario.detection.collision_factor
    for j, ax in enumerate(axes):
        ax.plot(L.t, L.r[:, j], label="residual r")
        ax.plot(L.t, L.r_ref[:, j], "--", linewidth=0.9, label="eq. (7) of the true τ_c")
        ax.plot(L.t, L.level[:, j], color="tab:orange", linewidth=0.6, label="contact level θ")
        ax.plot(L.t, -L.level[:, j], color="tab:orange", linewidth=0.6)
        if factor > 1.0:
            up = factor * L.level[:, j]
            ax.plot(L.t, up, color="r", linewidth=0.6, label=f"collision level {factor:g} θ")
            ax.plot(L.t, -up, color="r", linewidth=0.6)
        ax.set_ylabel(f"r{j + 1} [N·m]")
        _events(ax, result, label=j == 0)
    axes[0].legend(fontsize=7, loc="upper left")
    axes[0].set_title(f"{scenario.name}: residuals (paper Fig. 3); detection, switch dash-dotted")
    axes[-1].set_xlabel("t [s]")
    return fig


def stroboscopic(scenario: Scenario, result: RunResult, every: float = 0.25) -> Figure:
    """Paper Fig. 2: the planar arm every ``every`` seconds, obstacles, contact points."""
    L = result.log
    model = Planar2R(scenario.robot.planar2r)
    fig = Figure(figsize=(6, 6), layout="constrained")
    ax = fig.subplots()
    for obs in scenario.obstacles:
        if isinstance(obs, CircleObstacle):
            ax.add_patch(Circle(obs.center, obs.radius, color="0.8", zorder=0))
    colors = {Phase.FREE: "tab:blue", Phase.COLLISION: "tab:orange", Phase.HYBRID: "tab:green"}
    step = max(1, round(every / scenario.simulation.control_period))
    for k in range(0, L.t.size, step):
        pts = np.array([model.joint_position(L.q[k], j) for j in (1, 2, 3)])
        color = colors[Phase(int(L.phase[k]))]
        ax.plot(pts[:, 0], pts[:, 1], "-o", color=color, markersize=2, linewidth=1, alpha=0.7)
        if L.contact_link[k]:  # world x–z is the paper's plane
            ax.plot(L.contact_point[k, 0], L.contact_point[k, 2], "*", color="tab:red", ms=8)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("Stroboscopic view (blue free, orange collision, green hybrid; * contact)")
    ax.grid(alpha=0.3)
    return fig


def stroboscopic_3d(scenario: Scenario, result: RunResult, every: float = 0.1) -> Figure:
    """A URDF arm every ``every`` seconds (its joint origins joined), the obstacles and the
    contact points, in 3-D, coloured by phase (blue free, orange collision, green hybrid)."""
    import pinocchio as pin

    from sensorless.sim.obstacles import BoxObstacle, SphereObstacle
    from sensorless.sim.runner import build_model

    L = result.log
    model = build_model(scenario)
    m = model.model  # type: ignore[attr-defined]
    d = m.createData()
    fig = Figure(figsize=(7, 6), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    colors = {Phase.FREE: "tab:blue", Phase.COLLISION: "tab:orange", Phase.HYBRID: "tab:green"}
    step = max(1, round(every / scenario.simulation.control_period))
    seen = []
    for k in range(0, L.t.size, step):
        pin.forwardKinematics(m, d, L.q[k])
        pts = np.array([d.oMi[i].translation for i in range(m.njoints)])
        seen.append(pts)
        color = colors[Phase(int(L.phase[k]))]
        ax.plot(pts[:, 0], pts[:, 1], pts[:, 2], "-o", color=color, ms=2, lw=1, alpha=0.6)
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 24), np.linspace(0, np.pi, 12))
    for obs in scenario.obstacles:
        c = np.asarray(obs.center, dtype=float)
        if isinstance(obs, SphereObstacle):
            ax.plot_wireframe(
                c[0] + obs.radius * np.cos(u) * np.sin(v),
                c[1] + obs.radius * np.sin(u) * np.sin(v),
                c[2] + obs.radius * np.cos(v),
                color="0.6",
                linewidth=0.4,
            )
        elif isinstance(obs, BoxObstacle):
            ax.scatter(*c, color="0.6", marker="s", s=40)
    hit = np.isfinite(L.contact_point[:, 0])
    if hit.any():
        p = L.contact_point[hit]
        ax.scatter(p[:, 0], p[:, 1], p[:, 2], color="tab:red", marker="*", s=30, label="contact")
        ax.legend(fontsize=8)
    allpts = np.vstack(seen + [np.asarray(o.center, dtype=float)[None] for o in scenario.obstacles])
    ax.set_box_aspect(tuple(np.maximum(np.ptp(allpts, axis=0), 0.05)))  # metres look like metres
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(f"{scenario.name}: the arm every {every:g} s (blue free, orange collision)")
    return fig


def figures(scenario: Scenario, result: RunResult) -> dict[str, Figure]:
    """The figure set of a run, by file name."""
    L = result.log
    n = L.q.shape[1]
    if n != scenario.n:
        raise ValueError(f"the log has {n} joints, the scenario {scenario.n}")
    figs: dict[str, Figure] = {"residuals.png": residual_figure(scenario, result)}

    fig, ax = _timeplot(result, "q̇ [rad/s]", "Joint velocities, measured (true dotted) — Fig. 4")
    for j in range(n):
        ax.plot(L.t, L.qd_meas[:, j], label=f"q̇{j + 1}")
        ax.plot(L.t, L.qd[:, j], ":", color="k", linewidth=0.7)
    ax.legend(fontsize=7, ncol=min(n, 7))
    figs["joint_velocities.png"] = fig

    fig, ax = _timeplot(result, "τ [N·m]", "Commanded joint torques — Fig. 9")
    for j in range(n):
        ax.plot(L.t, L.tau[:, j], label=f"τ{j + 1}")
    ax.legend(fontsize=7, ncol=min(n, 7))
    figs["torques.png"] = fig

    fig, ax = _timeplot(result, "F [N]", "Contact force on the robot, plant truth — Fig. 7")
    ax.plot(L.t, np.linalg.norm(L.contact_force, axis=1))
    figs["contact_force.png"] = fig

    if result.switch_time is not None:
        fig, ax = _timeplot(result, "f [N·m]", "f = ‖r‖ (solid), f_d (dashed) — Fig. 5")
        ax.plot(L.t, L.f, label="f")
        ax.plot(L.t, L.f_d, "r--", label="f_d")
        ax.plot(L.t, np.linalg.norm(L.tau_c, axis=1), ":", linewidth=0.8, label="‖τ_c‖ (true)")
        ax.legend(fontsize=8)
        figs["force_norm.png"] = fig
        fig, ax = _timeplot(result, "s [rad/s]", "s (solid) and s_d (dashed) — Fig. 6")
        ax.plot(L.t, L.s, label="s")
        ax.plot(L.t, L.s_d, "r--", label="s_d")
        ax.legend(fontsize=8)
        figs["s.png"] = fig

    if scenario.robot.urdf:
        figs["stroboscopic_3d.png"] = stroboscopic_3d(scenario, result)
    circles = [o for o in scenario.obstacles if isinstance(o, CircleObstacle)]
    if scenario.robot.model == "planar2r" and circles:
        figs["stroboscopic.png"] = stroboscopic(scenario, result)
        fig, ax = _timeplot(result, "angle [deg]", "Contact point angle on the obstacle — Fig. 8")
        ax.plot(L.t, contact_angle_deg(L.contact_point, circles[0].center))
        figs["contact_angle.png"] = fig
        if result.switch_time is not None and scenario.hybrid is not None:
            figs["timeline.png"] = timeline_figure(scenario, result)
    return figs


def timeline_figure(scenario: Scenario, result: RunResult) -> Figure:
    """The run's timeline beside the paper's (Sect. V, Figs. 5, 7, 8): detection and switch
    instants (this run dash-dotted, the paper's dashed), ``f = ‖r‖`` against ``f_d``, the contact
    angle's excursion against the paper's 19° and the geometric limit, and the normal force
    against the paper's 40 % peak-to-peak bound, over the hybrid window."""

    L = result.log
    hyb = scenario.hybrid
    t_sw = result.switch_time
    if hyb is None or t_sw is None:
        raise ValueError("the timeline needs a run that switched to the hybrid law")
    circle = next(o for o in scenario.obstacles if isinstance(o, CircleObstacle))
    w = L.t >= t_sw + scenario.report.settle_after_switch
    fig = Figure(figsize=(8, 7.5), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    for ax in axes:
        ax.grid(alpha=0.3)
        _events(ax, result, label=ax is axes[0])  # this run's detection and switch
        for t, name in ((PAPER["detection_s"], "paper t_c"), (PAPER["switch_s"], "paper t_sw")):
            ax.axvline(t, color="tab:red", linestyle="--", linewidth=0.9)
            if ax is axes[0]:
                ax.annotate(f"{name} {t:.3f} s", (t, 0.8), xycoords=("data", "axes fraction"),
                            xytext=(3, 0), textcoords="offset points", fontsize=7,
                            color="tab:red", va="top")  # fmt: skip
    ax = axes[0]
    ax.plot(L.t, L.f, linewidth=0.8, label="f = ‖r‖")
    ax.axhline(hyb.f_d, color="tab:red", linestyle=":", label=f"f_d = {hyb.f_d:g} N·m")
    ax.set_ylabel("f [N·m]")
    ax.legend(fontsize=7, loc="lower right")
    ax.set_title(f"{scenario.name}: this run (dash-dotted) and the paper's timeline (dashed)")

    ax = axes[1]
    ang = contact_angle_deg(L.contact_point, circle.center)
    ax.plot(L.t, ang, linewidth=0.9, label="contact angle")
    if np.any(w) and np.any(np.isfinite(ang[w])):
        lo, hi = float(np.nanmin(ang[w])), float(np.nanmax(ang[w]))
        mid = 0.5 * (lo + hi)
        ax.axhspan(lo, hi, color="tab:blue", alpha=0.12, label=f"this run {hi - lo:.1f}°")
        ex = PAPER["contact_angle_excursion_deg"]
        ax.axhline(mid - ex / 2, color="tab:red", linestyle="--", linewidth=0.8)
        ax.axhline(mid + ex / 2, color="tab:red", linestyle="--", linewidth=0.8,
                   label=f"paper {ex:g}° (centred on this run)")  # fmt: skip
        b = run_excursion_bounds(scenario, Planar2R(scenario.robot.planar2r), L, t_sw)
        if b is not None and b.limit is not None:
            ax.axhline(mid - b.limit / 2, color="tab:green", linestyle=":", linewidth=1)
            ax.axhline(mid + b.limit / 2, color="tab:green", linestyle=":", linewidth=1,
                       label=f"geometric limit {b.limit:.1f}° (centred on this run)")  # fmt: skip
    ax.set_ylabel("angle [deg]")
    ax.legend(fontsize=7, loc="lower right")

    ax = axes[2]
    fn = np.linalg.norm(L.contact_force, axis=1)
    ax.plot(L.t, fn, linewidth=0.8, label="normal force (plant truth)")
    if np.any(w):
        mean = float(np.mean(fn[w]))
        ax.axhline(mean, color="k", linewidth=0.6)
        ax.axhspan(mean * 0.8, mean * 1.2, color="tab:red", alpha=0.1,
                   label="mean ± 20 % (paper: peak-to-peak < 40 % of the mean)")  # fmt: skip
        ax.axvspan(float(L.t[w][0]), float(L.t[-1]), color="0.5", alpha=0.07)
    ax.set_ylabel("F [N]")
    ax.set_xlabel("t [s]  (grey: hybrid window of the statistics)")
    ax.legend(fontsize=7, loc="upper right")
    return fig


def write_figures(scenario: Scenario, result: RunResult, out: Path) -> list[Path]:
    """Write the figure set into ``out``; returns the paths written."""
    return save_figures(figures(scenario, result), out)
