"""The numbers of a run (``summary.json``): one name and one meaning per quantity, for the
paper's 2R and for URDF arms. Every reference a result is held to is the plant's truth,
never the observer; ``f_*`` are statistics of ``f = ‖r‖``, what the hybrid law regulates.

Definitions (times [s] from the start of the run):

* ``contact_onset_s`` — first sample with the plant in contact; ``true_link`` — highest link
  in contact over the first 10 ms (the link hit, not later rolling);
* ``detection_s`` — first latched collision; ``detection_delay_s`` after the onset;
  ``false_alarms`` — separate episodes, armed, with some ``|r_i|`` over its contact level
  before the onset (or in the whole run without contact);
* ``isolated_link`` — eq. (8) over the first latched collision (last joint over its level at
  some sample of it); ``isolation_note`` — why an earlier link is named;
* ``residual_free_max_nm`` (per joint) over armed free-motion samples;
  ``residual_free_bound_nm`` — with exact sensing on MuJoCo, the first-order bound of
  :func:`free_motion_bound` (null otherwise); ``residual_error_max_nm`` — in contact,
  ``max |r − r_ref|`` against eq. (7) of the plant's mean contact torque;
* ``switch_s`` and the hybrid statistics over ``hybrid_window_s = [switch + settle, end]``:
  ``f_mean`` [N·m], ``f_error_rel``, ``f_peak_to_peak_rel`` (÷ f_d), ``s_rms_error`` [rad/s],
  ``normal_force_mean`` [N] and ``normal_force_peak_to_peak_rel`` (÷ mean) of the plant's
  contact force, ``contact_angle_excursion_deg`` (planar arm: polar angle of the contact
  point about the obstacle's centre) beside what the geometry allows it,
  ``contact_angle_excursion_limit_deg`` (any stroke of ``s_d`` along the contact curve) and
  ``contact_angle_excursion_expected_deg`` (the stroke from the switch configuration at the
  phase of ``s_d`` there; :mod:`sensorless.report.paper`); ``contact_lost`` — contact
  broken after the switch (or after the detection, without one);
* identification over ``identification_window_s``: the quasi-static window before the
  switch ``[switch − dwell, switch)``, or without a switch the last ``identify_window`` of
  the run, if the plant stayed in contact over it (``quasi_static_contact``); model-specific
  keys from :mod:`sensorless.report.identify` (URDF arms: on the link the plant says is in
  contact — eq. (8) may name an earlier one —, so identification given the link);
* ``max_abs_tau_nm`` — largest commanded torque;
* what a study scores detection on without re-running (ROC over the threshold scale,
  sensitivity): ``residual_free_peak_ratio``, ``residual_contact_peak_ratio``,
  ``crossing_ratio``, ``crossing_delay_s``, ``roc_exact_below_scale``,
  ``force_at_detection_n``, ``contact_force_before_detection_n``, ``contact_direction``,
  ``approach_speed_mps`` (:mod:`sensorless.report.sensitivity`); with ``[hit]``,
  ``hit_point_resolved`` (the rank fraction of the point it settled on);
* ``warnings`` — ``[{"code", "message"}]`` a reader must not miss
  (:func:`sensorless.sim.checks.run_warnings`: plant step too coarse for an obstacle, never
  touched, started in contact, missed contact, false alarm, contact lost, torque saturated,
  velocity or position limits); the command line prints them.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sensorless.core.model import RobotModel
from sensorless.core.planar2r import Planar2R
from sensorless.core.supervisor import Phase
from sensorless.report.identify import identify_planar2r, identify_urdf, isolate_urdf, rounded
from sensorless.report.outcomes import first_touch_path, run_outcomes
from sensorless.report.paper import contact_angle_deg, run_excursion_bounds
from sensorless.report.sensitivity import detection_keys
from sensorless.sim.checks import run_warnings
from sensorless.sim.obstacles import CircleObstacle
from sensorless.sim.runner import RunLog, RunResult
from sensorless.sim.scenario import Scenario

TRUE_LINK_WINDOW = 0.01  # s
HYBRID_KEYS = (  # null unless the hybrid phase ran long enough to settle
    "hybrid_window_s",
    "f_mean",
    "f_error_rel",
    "f_peak_to_peak_rel",
    "s_rms_error",
    "normal_force_mean",
    "normal_force_peak_to_peak_rel",
    "contact_angle_excursion_deg",
    "contact_angle_excursion_limit_deg",
    "contact_angle_excursion_expected_deg",
)


def count_episodes(mask: np.ndarray) -> int:
    """Number of runs of consecutive ``True`` in a boolean ``(N,)`` mask."""
    m = np.asarray(mask, dtype=bool)
    return int(np.count_nonzero(m[1:] & ~m[:-1]) + (1 if m.size and m[0] else 0))


def first_latch(L: RunLog) -> slice | None:
    """Samples of the first latched collision (from the latch to its recovery or the end)."""
    on = np.flatnonzero(L.collision)
    if not on.size:
        return None
    k0 = int(on[0])
    off = np.flatnonzero(L.collision[k0:] == 0)
    return slice(k0, k0 + int(off[0]) if off.size else len(L.t))


def free_motion_bound(model: RobotModel, scenario: Scenario, L: RunLog) -> float:
    """Stated bound [N·m] on the model-exact free-motion residual over MuJoCo.

    Semi-implicit Euler with step ``h`` integrates ``ṗ = τ − α`` with a one-sided rule while
    the observer uses the trapezoid (:mod:`sensorless.core.observer`): per step the two
    differ by ``(h²/2) d(τ − α)/dt``, plus terms of the same order from ``M(q)`` moving within
    the step. The residual's error is therefore first order in ``h``; the bound taken is
    ``2 h max_k ‖Δ(τ − α)_k / T_s‖_∞`` over the free-motion samples.
    """
    touching = np.flatnonzero(L.contact_link > 0)
    end = touching[0] if touching.size else len(L.t)
    idx = np.arange(1, end)
    if idx.size < 3:
        return math.nan
    a = np.array([model.alpha(L.q[k], L.qd[k]) for k in idx])
    pdot = L.tau[idx - 1] - a  # torque held over [t_{k−1}, t_k]
    rate = np.abs(np.diff(pdot, axis=0)) / scenario.simulation.control_period
    return 2.0 * scenario.plant.step * float(rate.max())


def isolation_note(scenario: Scenario, L: RunLog, true_link: int, iso: int, k: int) -> str:
    """Why eq. (8) names ``iso`` for a hit on ``true_link`` (sample ``k``: the detection)."""
    if iso == true_link:
        return "isolated link is the contacted link"
    if iso > true_link:
        return f"ERROR: isolation names link {iso}, beyond the contacted link {true_link}"
    F, p = L.contact_force[k], L.contact_point[k]
    parts = []
    for j in range(iso + 1, true_link + 1):
        peak = float(np.abs(L.r_ref[:, j - 1]).max())
        arm = float(abs(L.tau_c[k, j - 1]) / np.linalg.norm(F)) if np.any(F) else math.nan
        parts.append(
            f"joint {j}: {peak:.3g} N·m peak (contact level {L.level[k, j - 1]:.3g} N·m),"
            f" moment arm {arm * 1000:.1f} mm"
        )
    return (
        f"eq. (8) names link {iso}, the last joint whose residual crosses its level: the"
        f" contact torque on the joints after it stays under it because the contact normal"
        f" passes close to their axes (peak of eq. 7 of the true torque, and |τ_c,j| / ‖F‖"
        f" at detection, contact point {np.round(p, 3).tolist()} m): " + "; ".join(parts)
    )


def _hybrid(scenario: Scenario, model: RobotModel, L: RunLog, t_sw: float) -> dict[str, Any]:
    hyb = scenario.hybrid
    out: dict[str, Any] = {}
    if hyb is None:
        return out
    start = t_sw + scenario.report.settle_after_switch
    w = L.t >= start
    if not np.any(w):
        return out
    fn = np.linalg.norm(L.contact_force[w], axis=1)
    f_mean = float(np.mean(L.f[w]))
    out.update(
        hybrid_window_s=[rounded(start), rounded(float(L.t[-1]))],
        f_mean=rounded(f_mean, 9),
        f_error_rel=rounded(abs(f_mean - hyb.f_d) / hyb.f_d),
        f_peak_to_peak_rel=rounded(float(np.ptp(L.f[w])) / hyb.f_d),
        s_rms_error=rounded(float(np.sqrt(np.mean((L.s[w] - L.s_d[w]) ** 2))), 9),
        normal_force_mean=rounded(float(np.mean(fn)), 9),
        normal_force_peak_to_peak_rel=rounded(float(np.ptp(fn) / np.mean(fn)))
        if np.mean(fn) > 0
        else None,
    )
    circles = [o for o in scenario.obstacles if isinstance(o, CircleObstacle)]
    if scenario.robot.model == "planar2r" and circles:
        ang = contact_angle_deg(L.contact_point[w], circles[0].center)
        if np.any(np.isfinite(ang)):
            out["contact_angle_excursion_deg"] = rounded(float(np.nanmax(ang) - np.nanmin(ang)))
        b = run_excursion_bounds(scenario, model, L, t_sw)
        if b is not None:
            out["contact_angle_excursion_limit_deg"] = rounded(b.limit)
            out["contact_angle_excursion_expected_deg"] = rounded(b.expected)
    return out


def identification_window(scenario: Scenario, L: RunLog, t_sw: float | None) -> np.ndarray:
    """Sample indices of the identification window (module docstring)."""
    Ts = scenario.simulation.control_period
    if t_sw is not None and scenario.supervisor is not None:  # in samples, as the supervisor
        k_sw = int(np.searchsorted(L.t, t_sw - 0.5 * Ts))
        return np.arange(max(0, k_sw - round(scenario.supervisor.dwell / Ts)), k_sw)
    start = max(0, len(L.t) - round(scenario.report.identify_window / Ts))
    return np.arange(start, len(L.t))


def summarize(scenario: Scenario, result: RunResult, model: RobotModel) -> dict[str, Any]:
    """All summary metrics of one run (JSON-serializable; ``None`` where undefined)."""
    L = result.log
    Ts = scenario.simulation.control_period
    touching = np.flatnonzero(L.contact_link > 0)
    onset = float(L.t[touching[0]]) if touching.size else None
    # the samples within TRUE_LINK_WINDOW of the onset (half a period of slack for rounding)
    t_on = L.t[touching[0]] if touching.size else 0.0
    first_ms = touching[L.t[touching] <= t_on + TRUE_LINK_WINDOW + Ts / 2]
    true_link = int(L.contact_link[first_ms].max(initial=0))
    det = result.detection_time
    latch = first_latch(L)
    iso = int(L.link[latch].max()) if latch is not None else 0
    armed = L.t >= scenario.detection.arming_delay
    before = L.t < onset if onset is not None else np.ones(len(L.t), dtype=bool)
    over = armed & np.any(np.abs(L.r) > L.level, axis=1)
    sensing_exact = not scenario.sensors.counts_per_turn and scenario.sensors.velocity == "exact"
    out: dict[str, Any] = {
        "scenario": scenario.name,
        "seed": result.seed,
        "plant": scenario.plant.kind,
        "contact_onset_s": rounded(onset),
        "true_link": true_link,
        "detection_s": rounded(det),
        "detection_delay_s": rounded(det - onset)
        if det is not None and onset is not None
        else None,
        "false_alarms": count_episodes(over & before),
        "isolated_link": iso,
        "isolation_note": isolation_note(scenario, L, true_link, iso, latch.start)
        if latch is not None and true_link
        else None,
        "residual_free_max_nm": [
            rounded(float(v), 9) for v in np.abs(L.r[armed & before]).max(axis=0)
        ]
        if np.any(armed & before)
        else None,
        "residual_free_bound_nm": rounded(free_motion_bound(model, scenario, L))
        if sensing_exact and scenario.plant.kind == "mujoco"
        else None,
    }
    in_contact = touching[touching > 0]
    out["residual_error_max_nm"] = (
        rounded(float(np.abs(L.r[in_contact] - L.r_ref[in_contact]).max()))
        if in_contact.size
        else None
    )
    t_sw = result.switch_time
    out["switch_s"] = rounded(t_sw)
    out.update(dict.fromkeys(HYBRID_KEYS))
    if t_sw is not None:
        out.update(_hybrid(scenario, model, L, t_sw))
        out["contact_lost"] = bool(np.any(L.contact_link[L.t >= t_sw] == 0))
    else:
        out["contact_lost"] = bool(np.any(L.contact_link[latch.start :] == 0)) if latch else None
    w = identification_window(scenario, L, t_sw)
    held = bool(w.size and np.all(L.contact_link[w] > 0))
    out["identification_window_s"] = (
        [rounded(float(L.t[w[0]])), rounded(float(L.t[w[-1]]))] if w.size else None
    )
    out["quasi_static_contact"] = held
    link = int(L.contact_link[w].max()) if held else 0
    if not held:
        out["identification_note"] = "no quasi-static contact in the identification window"
    elif isinstance(model, Planar2R):
        out.update(identify_planar2r(model, L, w, iso))
    else:
        try:  # a shape that cannot serve identification must not stop the summary
            out.update(identify_urdf(scenario, model, L, w, link))
            out.update(isolate_urdf(scenario, model, L, w))
            # eq. (8) is a lower bound (a residual on joint k: the contact is on link >= k);
            # among the links the location fit finds consistent, the most proximal above it
            above = [j for j in out["isolation_location_set"] if j >= max(iso, 1)]
            out["isolated_link_combined"] = (
                min(above) if above else out["isolated_link_location"] or iso
            )
        except ValueError as exc:
            out["identification_note"] = f"identification not possible: {exc}"
    out["max_abs_tau_nm"] = rounded(float(np.abs(L.tau).max()))
    out.update(limits(model, L, Ts))
    # what the contact did: forces, impulse, the stop (the keys of the reactions study)
    for key, value in run_outcomes(L, model, scenario.free_motion.on_collision).items():
        out.setdefault(key, rounded(value) if isinstance(value, float) else value)
    # what a study scores detection on without re-running (ROC, sensitivity)
    reaction = scenario.free_motion.on_collision
    reacted = (  # the arm's command leaves the free motion's: at the latch, or the switch
        L.phase == Phase.HYBRID if reaction == "none" else np.maximum.accumulate(L.collision > 0)
    )
    dc = scenario.detection
    keys = detection_keys(
        L.t, L.r, L.level, armed, L.collision, L.contact_link > 0, L.contact_force, reacted,
        first_touch_path(L, model), None if dc.upper_thresholds else dc.collision_factor,
    )  # fmt: skip
    if scenario.hit is not None:  # the surface point [hit] settled on, as a rank fraction
        keys["hit_point_resolved"] = scenario.hit.point
    for key, value in keys.items():
        out[key] = _json_number(value)
    out["warnings"] = run_warnings(scenario, out, model)
    return out


def _json_number(value: Any) -> Any:
    """Floats rounded (9 digits), in lists too; None and other values as they are."""
    if isinstance(value, list):
        return [_json_number(v) for v in value]
    return rounded(value, 9) if isinstance(value, float) else value


def limits(model: RobotModel, L: RunLog, Ts: float) -> dict[str, Any]:
    """Effort saturation and the URDF's velocity and position limits over the run:
    ``saturated_s`` (time some command exceeded its effort limit, so that the drive gave the
    limit), ``saturated_joints`` (1-based), ``velocity_limit_ratio`` (largest ``|q̇_i| /
    limit_i``; null without limits) and ``position_limit_joints`` (joints outside their
    range at some sample)."""
    sat = np.any(L.tau != L.tau_cmd, axis=0)
    out: dict[str, Any] = {
        "saturated_s": rounded(float(np.count_nonzero(L.saturated)) * Ts),
        "saturated_joints": [int(j) + 1 for j in np.flatnonzero(sat)],
        "velocity_limit_ratio": None,
        "position_limit_joints": [],
    }
    vlim = getattr(model, "velocity_limit", None)
    if vlim is not None and np.any(np.isfinite(vlim)):
        out["velocity_limit_ratio"] = rounded(float(np.max(np.abs(L.qd) / vlim)), 4)
    bounds = getattr(model, "position_limits", None)
    if bounds is not None:
        lo, hi = bounds
        outside = np.any((L.q < lo) | (L.q > hi), axis=0)
        out["position_limit_joints"] = [int(j) + 1 for j in np.flatnonzero(outside)]
    return out
