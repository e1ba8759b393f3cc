"""Checks a scenario's numbers against what its plant can resolve, before any result is
trusted (:func:`plant_step_problem`), and the warnings of a finished run
(:func:`run_warnings`), each ``{"code": …, "message": …}``.

A compliant contact of stiffness ``k`` [N/m] on an effective mass ``m`` [kg] oscillates at
``ω = √(k/m)`` and relaxes at ``d/m`` (damping ``d`` [N·s/m]); a fixed-step integrator with
step ``h`` follows it only if ``h`` is a small fraction of ``1/ω``: with fewer than
:data:`STEPS_PER_PERIOD` steps per period the results change with the step (a 1e6 N/m
obstacle at ``h = 1 ms`` on the 2R arm: force statistics 10× off those at ``h = 0.1 ms``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sensorless.core.model import RobotModel
from sensorless.core.planar2r import Planar2R
from sensorless.sim.scenario import Scenario

STEPS_PER_PERIOD = 20
DETECTION_WINDOW = 0.05  # s: a contact this close to the end of the run may not be latched yet


def effective_mass_2r(model: Planar2R, q: np.ndarray) -> float:
    """Smallest effective mass [kg] of the 2R arm at its tip over all push directions at
    ``q`` (2,) [rad]: ``1 / λ_max(J M⁻¹ Jᵀ)`` — the lightest point an obstacle can meet."""
    _, l2 = model.link_lengths
    J = model.jacobian(q, 2, l2)
    lam = np.linalg.eigvalsh(J @ np.linalg.solve(model.M(q), J.T))
    return 1.0 / float(lam[-1])


def plant_step_problem(scenario: Scenario, model: RobotModel) -> str | None:
    """Why the plant step is too coarse for an obstacle, or None (module docstring). On the
    RK4 plant the obstacle's spring acts on the arm (effective mass at the tip, at ``q0``);
    on MuJoCo it carries the obstacle's own ``mass``."""
    h = scenario.plant.step
    worst: tuple[float, str] | None = None
    for i, obs in enumerate(scenario.obstacles):
        k = float(obs.stiffness)
        if not math.isfinite(k):
            continue  # fixed in the world: MuJoCo's rigid contact, no spring to resolve
        if scenario.plant.kind == "rk4" and isinstance(model, Planar2R):
            m, what = effective_mass_2r(model, np.array(scenario.simulation.q0)), "the arm's tip"
        else:
            m, what = float(obs.mass), "the obstacle"
        spring, relax = math.sqrt(k / m), float(obs.damping) / m
        rate = max(spring, relax)
        need = 2.0 * math.pi / (STEPS_PER_PERIOD * rate)
        if h > need and (worst is None or need < worst[0]):
            worst = (
                need,
                f"obstacles[{i}]: stiffness {k:g} N/m, damping {obs.damping:g} N·s/m on"
                f" {m:.3g} kg ({what}) oscillate or relax at {rate / (2 * math.pi):.3g} Hz;"
                f" plant.step = {h:g} s resolves it with"
                f" {2 * math.pi / (rate * h):.2g} steps per period: set plant.step <="
                f" {need:.2g} s"
                + (f", or raise obstacles[{i}].mass" if what == "the obstacle" else "")
                + (" (or lower its damping)" if relax > spring else " (or a softer obstacle)")
                + " for results that do not depend on the step",
            )
    return worst[1] if worst else None


def run_warnings(scenario: Scenario, summary: dict[str, Any], model: RobotModel) -> list[dict]:
    """What a reader of the summary must not miss: each ``{"code", "message"}``."""
    out = []

    def add(code: str, message: str) -> None:
        out.append({"code": code, "message": message})

    step = plant_step_problem(scenario, model)
    if step:
        add("plant_step_too_coarse", step)
    onset, det = summary.get("contact_onset_s"), summary.get("detection_s")
    if scenario.obstacles and onset is None and scenario.report.expect_contact:
        add("never_touched", "the arm never touched an obstacle: no collision to detect")
    if onset is not None and onset <= scenario.simulation.control_period * (1 + 1e-9):
        add(
            "started_in_contact",
            f"the arm is in contact within the first sample (onset {onset} s): the observer"
            " starts with r = 0 and reads the contact force as it builds up (eq. 7), not as an"
            " impact; move q0 or the obstacle",
        )
    end = scenario.simulation.duration
    if onset is not None and det is None and end - onset >= DETECTION_WINDOW:
        add("missed_contact", f"contact from {onset} s was never detected (latched)")
    if summary.get("false_alarms"):
        add(
            "false_alarm",
            f"{summary['false_alarms']} episode(s) over the contact level before any contact",
        )
    if summary.get("switch_s") is not None and summary.get("contact_lost"):
        add("contact_lost", "contact broke under hybrid force/motion control")
    if summary.get("saturated_s"):
        add(
            "torque_saturated",
            f"commands exceeded the effort limits for {summary['saturated_s']} s on joints"
            f" {summary['saturated_joints']}: the drives gave their limit",
        )
    ratio = summary.get("velocity_limit_ratio")
    if ratio is not None and ratio > 1.0:
        add("velocity_limit", f"a joint reached {ratio:.3g}× its URDF velocity limit")
    if summary.get("position_limit_joints"):
        add("position_limit", f"joints {summary['position_limit_joints']} left their range")
    return out
