"""Contact identification of a run, model by model, against the plant's truth.

* planar 2R (eqs. 9–10): link 2 with the tangential assumption ``²F_x ≈ 0`` gives the
  contact distance ``d2`` and the normal force, compared with the plant's point and force;
* URDF arms: the point force by least squares through the contact Jacobian at the true
  point, and the contact location from the residual alone over the link's collision surface.

Both use the mean residual and measured ``q`` over one quasi-static window.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sensorless.core.identification import (
    NotIdentifiable,
    identify_link2_tangential,
    identify_point_force,
    locate_contact,
)
from sensorless.core.model import RobotModel
from sensorless.core.planar2r import Planar2R
from sensorless.sim.runner import RunLog
from sensorless.sim.scenario import Scenario


def rounded(x: float | None, digits: int = 6) -> float | None:
    """JSON number: None for None or non-finite, else rounded to ``digits``."""
    return None if x is None or not math.isfinite(float(x)) else round(float(x), digits)


def identify_planar2r(model: Planar2R, L: RunLog, w: np.ndarray, link: int) -> dict[str, Any]:
    """eqs. (9)–(10), tangential contact on link 2, over window ``w`` (sample indices)."""
    out: dict[str, Any] = dict.fromkeys(
        (
            "identified_contact_distance_m",
            "true_contact_distance_m",
            "identified_normal_force_n",
            "true_normal_force_n",
        )
    )
    if link != 2:
        out["identification_note"] = "eq. (9): on link 1 only d1·F_y is identifiable"
        return out
    try:
        ident = identify_link2_tangential(model, L.q_meas[w].mean(axis=0), L.r[w].mean(axis=0))
        out["identified_contact_distance_m"] = rounded(ident.d2, 9)
        out["identified_normal_force_n"] = rounded(abs(ident.Fy), 9)
        out["identification_note"] = "eq. (10) with ²F_x ≈ 0 (smooth obstacle)"
    except NotIdentifiable as exc:
        out["identification_note"] = str(exc)
    if np.all(L.contact_link[w] == 2):
        # the world x–z plane is the paper's plane (sensorless.sim.obstacles)
        d = [
            float(np.hypot(*(L.contact_point[k, [0, 2]] - model.joint_position(L.q[k], 2))))
            for k in w
        ]
        out["true_contact_distance_m"] = rounded(float(np.mean(d)), 9)
        out["true_normal_force_n"] = rounded(
            float(np.mean(np.linalg.norm(L.contact_force[w], axis=1))), 9
        )
    return out


def identify_urdf(
    scenario: Scenario, model: RobotModel, L: RunLog, w: np.ndarray, link: int
) -> dict[str, Any]:
    """Point force at the true point and location over the link's surface, window ``w``."""
    from sensorless.core.pinocchio_model import PinocchioModel
    from sensorless.core.surfaces import candidate_jacobians, surface_candidates

    if not isinstance(model, PinocchioModel) or scenario.urdf is None:
        raise TypeError("URDF identification needs a PinocchioModel and the scenario's URDF")
    rep = scenario.report
    q = L.q_meas[w].mean(axis=0)
    r = L.r[w].mean(axis=0)
    F_true = L.contact_force[w].mean(axis=0)
    p_true = np.nanmean(L.contact_point[w], axis=0)
    out: dict[str, Any] = {"contact_force_n": rounded(float(np.linalg.norm(F_true)), 4)}
    frame = model.joint_names[link - 1]
    J = model.point_jacobian(q, frame, model.joint_placement(q, frame).actInv(p_true))
    try:
        est = identify_point_force(J, r)
        out["force_error_rel"] = rounded(
            float(np.linalg.norm(est.force - F_true) / np.linalg.norm(F_true)), 9
        )
        out["force_note"] = f"rank J_cᵀ = {est.rank}"
    except NotIdentifiable as exc:
        out["force_error_rel"] = None
        out["force_note"] = str(exc)
    cand = surface_candidates(model, scenario.urdf, link, rep.location_spacing)
    P, N, Jc = candidate_jacobians(model, q, cand)
    tol = rep.location_tolerance * float(np.linalg.norm(r))
    first = locate_contact(r, list(Jc), list(N), tol)
    near = {
        int(i)
        for i in np.flatnonzero(np.linalg.norm(P - P[first.index], axis=1) <= rep.location_radius)
    }
    loc = locate_contact(r, list(Jc), list(N), tol, near)
    spread = max((float(np.linalg.norm(P[i] - P[loc.index])) for i in loc.ambiguous), default=0.0)
    out["location_error_m"] = rounded(float(np.linalg.norm(P[loc.index] - p_true)), 4)
    out["location_identifiable"] = not loc.ambiguous
    out["location_note"] = (
        f"{len(loc.ambiguous)} candidates farther than {rep.location_radius} m explain r as well"
        f" (within {tol:.3g} N·m), up to {spread:.3f} m away"
        if loc.ambiguous
        else f"unique within {rep.location_radius} m among {len(P)} candidates"
    )
    return out


UNEXPLAINED = 0.1  # share of ‖r‖ the best frictionless contact may leave unexplained


def isolate_urdf(scenario: Scenario, model: RobotModel, L: RunLog, w: np.ndarray) -> dict[str, Any]:
    """Isolation by contact location over every link's surface (beside eq. 8): the mean
    residual and measured ``q`` over window ``w``; candidates every ``location_spacing``."""
    from sensorless.core.identification import isolate_by_location
    from sensorless.core.pinocchio_model import PinocchioModel
    from sensorless.core.surfaces import candidate_jacobians, surface_candidates

    if not isinstance(model, PinocchioModel):
        raise TypeError("location isolation needs a PinocchioModel")
    q = L.q_meas[w].mean(axis=0)
    r = L.r[w].mean(axis=0)
    geom = model.collision_geometry()
    links = sorted({int(o.parentJoint) for o in geom.geometryObjects if o.parentJoint > 0})
    cands = {}
    for j in links:
        _, N, J = candidate_jacobians(
            model, q, surface_candidates(model, None, j, scenario.report.location_spacing)
        )
        cands[j] = (J, N)
    norm = float(np.linalg.norm(r))
    tol = scenario.report.location_tolerance * norm
    iso = isolate_by_location(r, cands, tol)
    if iso.fit > UNEXPLAINED * norm:  # no single frictionless contact gives this residual
        return {
            "isolated_link_location": 0,
            "isolation_location_set": [],
            "isolation_location_fit_nm": rounded(iso.fit, 6),
            "isolation_location_note": (
                f"no link's surface explains r: the best, link {iso.link}, leaves"
                f" {iso.fit / norm:.0%} of ‖r‖ (more than {UNEXPLAINED:.0%}: more than one"
                " contact, or the plant's shape is not the model's)"
            ),
        }
    return {
        "isolated_link_location": iso.link,
        "isolation_location_set": list(iso.consistent),
        "isolation_location_fit_nm": rounded(iso.fit, 6),
        "isolation_location_note": (
            f"links {list(iso.consistent)} explain r within {tol:.3g} N·m"
            if len(iso.consistent) > 1
            else f"only link {iso.link} explains r within {tol:.3g} N·m"
        ),
    }
