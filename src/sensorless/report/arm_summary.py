"""Numbers of a URDF-arm run (``summary.json``): detection, isolation, residual accuracy,
identification of force and location in quasi-static contact, hybrid regulation.

Every reference value comes from MuJoCo (contact torque, point and force), never from the
observer: the residual is compared with eq. (7) applied to MuJoCo's contact torque.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pinocchio as pin

from sensorless.core.identification import NotIdentifiable, identify_point_force, locate_contact
from sensorless.core.pinocchio_model import (
    PinocchioModel,
    candidate_jacobians,
    surface_candidates,
)
from sensorless.sim.arm_runner import ArmRunResult
from sensorless.sim.arm_scenario import ArmScenario


def _f(x: float | None, digits: int = 6) -> float | None:
    return None if x is None or not math.isfinite(x) else round(float(x), digits)


def free_motion_bound(model: PinocchioModel, scenario: ArmScenario, result: ArmRunResult) -> float:
    """Stated bound [N·m] on the model-exact free-motion residual.

    Semi-implicit Euler with step ``h`` integrates ``ṗ = τ − α`` with a one-sided rule while
    the observer uses the trapezoid (module :mod:`sensorless.core.observer`): per step the
    two differ by ``(h²/2) d(τ − α)/dt``, plus terms of the same order from ``M(q)`` moving
    within the step. The residual's error is therefore first order in ``h``; the bound taken
    is ``2 h max_k ‖Δ(τ − α)_k / T_s‖_∞`` over the free-motion samples.
    """
    L = result.log
    touching = np.flatnonzero(L.contact_link > 0)
    end = touching[0] if touching.size else len(L.t)
    idx = np.arange(1, end)  # free motion before the first contact
    if idx.size < 3:
        return math.nan
    a = np.array([model.alpha(L.q[k], L.qd[k]) for k in idx])
    pdot = L.tau[idx - 1] - a  # torque held over [t_{k−1}, t_k]
    Ts = scenario.simulation.control_period
    rate = np.abs(np.diff(pdot, axis=0)) / Ts
    return 2.0 * scenario.simulation.plant_step * float(rate.max())


def _isolation_note(
    scenario: ArmScenario, result: ArmRunResult, true_link: int, k_det: int | None
) -> str:
    iso = result.isolated_link
    if iso == true_link:
        return "isolated link is the contacted link"
    if iso > true_link:
        return f"ERROR: isolation names link {iso}, beyond the contacted link {true_link}"
    L = result.log
    k = k_det if k_det is not None else int(np.argmax(np.abs(L.tau_c).sum(axis=1)))
    thr = scenario.detection.thresholds
    F, p = L.contact_force[k], L.contact_point[k]
    parts = []
    for j in range(iso + 1, true_link + 1):
        peak = float(np.abs(L.r_ref[:, j - 1]).max())
        arm = float(abs(L.tau_c[k, j - 1]) / np.linalg.norm(F)) if np.any(F) else math.nan
        parts.append(
            f"joint {j}: {peak:.3g} N·m peak (threshold {thr[j - 1]} N·m), moment arm"
            f" {arm * 1000:.1f} mm"
        )
    return (
        f"eq. (8) names link {iso}, the last joint whose residual crosses its threshold: the"
        f" contact torque on the joints after it stays under threshold because the contact"
        f" normal passes close to their axes (peak of eq. 7 of the true torque, and"
        f" |τ_c,j| / ‖F‖ at detection, contact point {np.round(p, 3).tolist()} m): "
        + "; ".join(parts)
    )


def summarize_arm(
    scenario: ArmScenario, result: ArmRunResult, model: PinocchioModel
) -> dict[str, Any]:
    """Summary of an arm run (see the README for each key's meaning)."""
    L = result.log
    Ts = scenario.simulation.control_period
    rep = scenario.report
    touching = np.flatnonzero(L.contact_link > 0)
    onset = float(L.t[touching[0]]) if touching.size else None
    # the link hit: highest link in contact over the first 10 ms (not later rolling)
    true_link = int(L.contact_link[touching[: round(0.01 / Ts) + 1]].max(initial=0))
    det = result.detection_time
    k_det = None if det is None else round(det / Ts)
    false_alarm = det is not None and (onset is None or det < onset)
    pre = slice(0, touching[0]) if touching.size else slice(None)
    out: dict[str, Any] = {
        "scenario": scenario.name,
        "contact_onset_s": _f(onset),
        "detection_s": _f(det),
        "detection_delay_s": _f(det - onset) if det is not None and onset is not None else None,
        "false_alarm": bool(false_alarm),
        "true_link": true_link,
        "isolated_link": int(result.isolated_link),
        "isolation_note": _isolation_note(scenario, result, true_link, k_det)
        if true_link and det is not None
        else None,
        "residual_free_max_nm": _f(float(np.abs(L.r[pre]).max())),
        "residual_free_bound_nm": _f(free_motion_bound(model, scenario, result)),
    }
    in_contact = touching[touching > 0]
    out["residual_error_max_nm"] = (
        _f(float(np.abs(L.r[in_contact] - L.r_ref[in_contact]).max())) if in_contact.size else None
    )
    # quasi-static identification over the last identify_window of the run
    w = np.arange(len(L.t) - round(rep.identify_window / Ts), len(L.t))
    held = bool(np.all(L.contact_link[w] > 0))
    out.update(_identify(scenario, model, L, w) if held and true_link else _no_identification())
    out["quasi_static_contact"] = held
    # hybrid regulation
    sw = result.switch_time
    out["switch_s"] = _f(sw)
    if sw is not None and scenario.hybrid is not None:
        k_sw = round(sw / Ts)
        settled = L.t >= sw + rep.settle_after_switch
        f_mean = float(np.mean(L.f[settled])) if settled.any() else math.nan
        out["f_mean"] = _f(f_mean)
        out["f_d"] = scenario.hybrid.f_d
        out["f_error_rel"] = _f(abs(f_mean - scenario.hybrid.f_d) / scenario.hybrid.f_d)
        out["f_peak_to_peak_rel"] = _f(float(np.ptp(L.f[settled])) / scenario.hybrid.f_d)
        out["contact_lost"] = bool(np.any(L.contact_link[k_sw:] == 0))
        out["hybrid_window_s"] = [_f(sw + rep.settle_after_switch), _f(float(L.t[-1]))]
    else:
        out["f_mean"] = None
        out["contact_lost"] = (
            bool(np.any(L.contact_link[k_det:] == 0)) if k_det is not None else None
        )
    out["max_abs_tau_nm"] = _f(float(np.abs(L.tau).max()))
    return out


def _no_identification() -> dict[str, Any]:
    return {
        "force_error_rel": None,
        "force_note": "no quasi-static contact in the identification window",
        "location_error_m": None,
        "location_identifiable": False,
        "location_note": "no quasi-static contact in the identification window",
    }


def _identify(
    scenario: ArmScenario, model: PinocchioModel, L: Any, w: np.ndarray
) -> dict[str, Any]:
    rep = scenario.report
    q = L.q_meas[w].mean(axis=0)
    r = L.r[w].mean(axis=0)
    F_true = L.contact_force[w].mean(axis=0)
    p_true = np.nanmean(L.contact_point[w], axis=0)
    link = int(L.contact_link[w].max())
    out: dict[str, Any] = {"contact_force_n": _f(float(np.linalg.norm(F_true)), 4)}
    # force at the known (true) point: least squares through the contact Jacobian
    fid = model.model.getJointId(model.joint_names[link - 1])
    oMi = _joint_placement(model, q, fid)
    J = model.point_jacobian(q, model.joint_names[link - 1], oMi.actInv(p_true))
    try:
        est = identify_point_force(J, r)
        out["force_error_rel"] = _f(
            float(np.linalg.norm(est.force - F_true) / np.linalg.norm(F_true)), 9
        )
        out["force_note"] = f"rank J_cᵀ = {est.rank}"
    except NotIdentifiable as exc:
        out["force_error_rel"] = None
        out["force_note"] = str(exc)
    # location from the residual alone, over the link's collision surface
    cand = surface_candidates(model, scenario.urdf, link, rep.location_spacing)
    P, N, Jc = candidate_jacobians(model, q, cand)
    tol = rep.location_tolerance * float(np.linalg.norm(r))
    first = locate_contact(r, list(Jc), list(N), tol)
    near = set(np.flatnonzero(np.linalg.norm(P - P[first.index], axis=1) <= rep.location_radius))
    loc = locate_contact(r, list(Jc), list(N), tol, near)
    spread = max((float(np.linalg.norm(P[i] - P[loc.index])) for i in loc.ambiguous), default=0.0)
    out["location_error_m"] = _f(float(np.linalg.norm(P[loc.index] - p_true)), 4)
    out["location_identifiable"] = not loc.ambiguous
    out["location_note"] = (
        f"{len(loc.ambiguous)} candidates farther than {rep.location_radius} m explain r as well"
        f" (within {tol:.3g} N·m), up to {spread:.3f} m away"
        if loc.ambiguous
        else f"unique within {rep.location_radius} m among {len(P)} candidates"
    )
    return out


def _joint_placement(model: PinocchioModel, q: np.ndarray, joint_id: int) -> pin.SE3:
    pin.forwardKinematics(model.model, model.data, q)
    return model.data.oMi[joint_id]
