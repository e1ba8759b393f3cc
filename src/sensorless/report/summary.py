"""Scalar results of a 2R run, as written to ``summary.json``.

Definitions (all times [s] from the start of the run):

* ``contact_onset_s`` — first sample at which the plant is in contact;
* ``detection_s`` — first armed sample with some ``|r_i|`` over its threshold (the
  supervisor's switch to the collision phase); ``false_alarms`` counts separate
  over-threshold episodes, armed, before ``contact_onset_s``;
* ``switch_s`` — switch to hybrid control;
* hybrid statistics over ``hybrid_window_s = [switch_s + settle, end]``;
* identification (eqs. 9–10, tangential assumption) from the mean residual and measured
  ``q`` over the quasi-static window ``[switch_s − dwell, switch_s)``, against the plant's
  mean contact distance and normal force over the same samples.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sensorless.core.identification import NotIdentifiable, identify_link2_tangential
from sensorless.core.planar2r import Planar2R
from sensorless.sim.runner import RunResult
from sensorless.sim.scenario import Scenario


def _f(x: float | np.floating | None) -> float | None:
    return None if x is None or not math.isfinite(float(x)) else float(x)


def count_episodes(mask: np.ndarray) -> int:
    """Number of runs of consecutive ``True`` in a boolean ``(N,)`` mask."""
    m = np.asarray(mask, dtype=bool)
    return int(np.count_nonzero(m[1:] & ~m[:-1]) + (1 if m.size and m[0] else 0))


def summarize(scenario: Scenario, result: RunResult) -> dict[str, Any]:
    """All summary metrics of one run (JSON-serializable; ``None`` where undefined)."""
    L = result.log
    thr = np.array(scenario.detection.thresholds)
    in_contact = L.contact_link > 0
    onset = float(L.t[np.argmax(in_contact)]) if in_contact.any() else None
    armed = L.t >= scenario.detection.arming_delay
    over = armed & np.any(np.abs(L.r) > thr, axis=1)
    before = L.t < onset if onset is not None else np.ones_like(L.t, dtype=bool)
    out: dict[str, Any] = {
        "scenario": scenario.name,
        "contact_onset_s": onset,
        "true_link": int(L.contact_link[np.argmax(in_contact)]) if onset is not None else 0,
        "detection_s": _f(result.detection_time),
        "detection_delay_s": (
            _f(result.detection_time - onset)
            if result.detection_time is not None and onset is not None
            else None
        ),
        "false_alarms": count_episodes(over & before),
        "max_abs_residual_free_nm": [float(v) for v in np.abs(L.r[armed & before]).max(axis=0)]
        if np.any(armed & before)
        else None,
        "isolated_link": int(result.isolated_link),
        "switch_s": _f(result.switch_time),
        "max_abs_tau": float(np.abs(L.tau).max()),
    }
    keys_hybrid = (
        "hybrid_window_s",
        "f_mean",
        "f_peak_to_peak",
        "s_rms_error",
        "normal_force_mean",
        "normal_force_peak_to_peak",
        "normal_force_peak_to_peak_rel",
        "contact_angle_excursion_deg",
        "contact_lost",
    )
    keys_ident = (
        "identified_contact_distance_m",
        "true_contact_distance_m",
        "identified_normal_force_n",
        "true_normal_force_n",
    )
    out.update(dict.fromkeys(keys_hybrid + keys_ident))
    t_sw = result.switch_time
    if t_sw is None:
        return out
    start = t_sw + scenario.report.settle_after_switch
    w = L.t >= start
    after = L.t >= t_sw
    out["contact_lost"] = bool(np.any(L.contact_link[after] == 0))
    if np.any(w):
        fn = L.normal_force[w]
        ang = np.degrees(L.contact_angle[w])
        out.update(
            hybrid_window_s=[float(start), float(L.t[-1])],
            f_mean=float(np.mean(L.f[w])),
            f_peak_to_peak=float(np.ptp(L.f[w])),
            s_rms_error=float(np.sqrt(np.mean((L.s[w] - L.s_d[w]) ** 2))),
            normal_force_mean=float(np.mean(fn)),
            normal_force_peak_to_peak=float(np.ptp(fn)),
            normal_force_peak_to_peak_rel=float(np.ptp(fn) / np.mean(fn))
            if np.mean(fn) > 0
            else None,
            contact_angle_excursion_deg=_f(np.nanmax(ang) - np.nanmin(ang))
            if np.any(np.isfinite(ang))
            else None,
        )
    qs = (L.t >= t_sw - scenario.supervisor.dwell) & (L.t < t_sw)
    if np.any(qs) and result.isolated_link == 2:
        model = Planar2R(scenario.robot)
        try:
            ident = identify_link2_tangential(
                model, L.q_meas[qs].mean(axis=0), L.r[qs].mean(axis=0)
            )
        except NotIdentifiable:
            ident = None
        if ident is not None:
            out["identified_contact_distance_m"] = ident.d2
            out["identified_normal_force_n"] = abs(ident.Fy)
        if np.all(L.contact_link[qs] == 2):
            out["true_contact_distance_m"] = float(np.mean(L.contact_d[qs]))
            out["true_normal_force_n"] = float(np.mean(L.normal_force[qs]))
    return out
