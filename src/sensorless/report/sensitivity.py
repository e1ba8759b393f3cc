"""What a study needs of each run to score detection without running it again.

A study asks how the detector would have done at other thresholds (an ROC over the
threshold scale), how small a contact it notices, how fast the hit was and from where. The
residual of a run does not depend on the threshold until the first latch — the controller
only reacts after it — so the first crossing of ``c θ`` (scale ``c``, contact levels ``θ``
of the run, per joint) is read off the stored residual exactly for every ``c`` whose
crossing comes no later than the run's own latch; with ``free_motion.on_collision =
"none"`` (nothing reacts) for every ``c``. Keys (plant truth, never the observer, for
every force and direction):

* ``residual_free_peak_ratio`` — ``max_k max_i |r_i| / θ_i`` over the armed free-motion
  samples (before the contact onset; the whole run without contact): a false alarm at
  scale ``c`` iff it exceeds ``c``;
* ``residual_contact_peak_ratio`` — the same from the onset to the end of the run: the
  contact is noticed at scale ``c`` iff it exceeds ``c``;
* ``detection_delay_at_scale_s`` — for each scale of :data:`ROC_SCALES`, the delay [s]
  from the onset to the first armed sample with some ``|r_i| > c θ_i`` (null: never);
* ``roc_exact_up_to_scale`` — the largest scale whose crossing precedes the run's latch
  (every scale without a reaction): above it, the stored residual is the reacted run's;
* ``force_at_detection_n`` — ``‖F‖`` at the latch [N]; ``contact_force_before_detection_n``
  — its largest value from the onset to the latch (what went unnoticed before it);
* ``contact_direction`` — unit mean contact force on the robot over the first 10 ms of
  contact, world frame (3,);
* ``approach_speed_mps`` — speed of the first touching point of the robot into the
  contact (along ``−contact_direction``) over the sample before the onset [m/s] (null
  without the model's kinematics).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

# 20 a decade from 0.05 to 50, with 1 (the run's own threshold), 10, 0.1 exactly on the grid
ROC_SCALES = tuple(float(10.0 ** (k / 20)) for k in range(-26, 35))
DIRECTION_WINDOW = 0.01  # s of contact the direction is averaged over


def _ratio(r: np.ndarray, level: np.ndarray) -> np.ndarray:
    """``max_i |r_i| / θ_i`` per sample (N,)."""
    return np.max(np.abs(r) / level, axis=1)


def detection_keys(
    t: np.ndarray,
    r: np.ndarray,
    level: np.ndarray,
    armed: np.ndarray,
    collision: np.ndarray,
    contact: np.ndarray,
    force: np.ndarray,
    reaction: str,
    point_path: np.ndarray | None = None,
) -> dict[str, Any]:
    """The module's keys from a run's signals.

    Parameters
    ----------
    t : (N,) [s];  r, level : (N, n) residual and contact level [N·m]
    armed : (N,) bool — detection armed;  collision : (N,) — latched (nonzero)
    contact : (N,) bool — the plant in contact;  force : (N, 3) contact force on the
        robot, world [N];  reaction : the run's strategy (``"none"``: nothing reacts)
    point_path : (N, 3) world path of the first touching point of the robot [m], or None
    """
    m = _ratio(r, level)
    on = np.flatnonzero(contact)
    k0 = int(on[0]) if on.size else len(t)
    free = armed.copy()
    free[k0:] = False
    out: dict[str, Any] = {
        "residual_free_peak_ratio": float(m[free].max()) if np.any(free) else None,
        "residual_contact_peak_ratio": None,
        "detection_delay_at_scale_s": None,
        "roc_exact_up_to_scale": None,
        "force_at_detection_n": None,
        "contact_force_before_detection_n": None,
        "contact_direction": None,
        "approach_speed_mps": None,
    }
    if not on.size:
        return out
    after = np.arange(k0, len(t))
    live = after[armed[k0:]]
    out["residual_contact_peak_ratio"] = float(m[live].max()) if live.size else None
    # the first crossing of c θ after the onset, for every scale at once: the running max
    # of m is monotone, so the first sample where it exceeds c is a sorted search
    run_max = np.maximum.accumulate(np.where(armed[k0:], m[k0:], -np.inf))
    first = np.searchsorted(run_max, np.asarray(ROC_SCALES), side="right")
    out["detection_delay_at_scale_s"] = [
        float(t[k0 + i] - t[k0]) if i < len(run_max) else None for i in first.tolist()
    ]
    latched = np.flatnonzero(collision)
    if reaction == "none" or not latched.size:
        out["roc_exact_up_to_scale"] = max(ROC_SCALES)
    else:  # scales whose crossing (before the onset too) comes by the latch
        upto = np.max(np.where(armed[: latched[0] + 1], m[: latched[0] + 1], 0.0))
        exact = [c for c in ROC_SCALES if c < upto]
        out["roc_exact_up_to_scale"] = max(exact) if exact else None
    fn = np.linalg.norm(force, axis=1)
    if latched.size and latched[0] >= k0:
        k1 = int(latched[0])
        out["force_at_detection_n"] = float(fn[k1])
        out["contact_force_before_detection_n"] = float(fn[k0 : k1 + 1].max())
    w = on[t[on] <= t[k0] + DIRECTION_WINDOW + 1e-12]
    F = force[w].mean(axis=0)
    if np.linalg.norm(F) > 0:
        d = F / np.linalg.norm(F)
        out["contact_direction"] = [float(v) for v in d]
        if point_path is not None and k0 > 0:
            v = (point_path[k0] - point_path[k0 - 1]) / (t[k0] - t[k0 - 1])
            speed = float(-v @ d)
            out["approach_speed_mps"] = speed if math.isfinite(speed) else None
    return out
