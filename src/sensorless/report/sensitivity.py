"""What a study needs of each run to score detection without running it again.

A study asks how the detector would have done at other thresholds (an ROC over the
threshold scale), how small a contact it notices, how fast the hit was and from where. The
residual of a run does not depend on the threshold until the arm reacts — at the first
latch, or, for ``on_collision = "none"``, at the switch to
the hybrid law, if any — so the first crossing of ``c θ`` (scale ``c`` of the run's latch
levels ``θ``: the contact thresholds times ``detection.collision_factor``) is read off the
stored residual exactly for every ``c`` whose crossing comes before the reaction. Keys
(plant truth, never the observer, for every force and direction):

* ``residual_free_peak_ratio`` — ``max_k max_i |r_i| / θ_i`` over the armed free-motion
  samples (before the contact onset; the whole run without contact): a false alarm at
  scale ``c`` iff it exceeds ``c``;
* ``residual_contact_peak_ratio`` — the same from the onset to the end of the run;
* ``crossing_ratio``, ``crossing_delay_s`` — the staircase of the running maximum of
  ``max_i |r_i| / θ_i`` over the armed samples from the onset on: each entry a new maximum
  (kept when it exceeds the last kept one by more than :data:`RECORD_STEP`, relative) and
  its delay [s] after the onset; the first crossing of scale ``c`` is the delay of the first
  entry above ``c`` (:func:`first_crossing`), exact to that step in level;
* ``roc_exact_below_scale`` — the largest ratio reached before the reaction: every scale
  below it is exact (0: the reaction came first; null: nothing reacted, every scale exact);
* ``force_at_detection_n`` — ``‖F‖`` at the latch [N]; ``contact_force_before_detection_n``
  — its largest value from the onset to the latch (what went unnoticed before it);
* ``contact_direction`` — unit mean contact force on the robot over the first 10 ms of
  contact, world frame (3,);
* ``approach_speed_mps`` — speed of the first touching point of the robot into the
  contact (along ``−contact_direction``) over the sample before the onset [m/s] (null
  without the model's kinematics).

Runs whose latch uses libfranka's collision behaviour (``detection.upper_thresholds``) get
null ROC keys: their latch level changes with the motion phase, not one scale of ``θ``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

RECORD_STEP = 1e-3  # relative step between kept staircase entries (0.1 % of the level)
DIRECTION_WINDOW = 0.01  # s of contact the direction is averaged over
ROC_KEYS = ("residual_free_peak_ratio", "residual_contact_peak_ratio", "crossing_ratio",
            "crossing_delay_s", "roc_exact_below_scale")  # fmt: skip
SENSITIVITY_KEYS = ("force_at_detection_n", "contact_force_before_detection_n",
                    "contact_direction", "approach_speed_mps")  # fmt: skip


def first_crossing(ratio: Sequence[float], delay: Sequence[float], c: float) -> float | None:
    """Delay [s] after the onset of the first crossing of scale ``c`` (None: never), from a
    run's ``crossing_ratio`` and ``crossing_delay_s``."""
    i = int(np.searchsorted(np.asarray(ratio, dtype=float), c, side="right"))
    return float(delay[i]) if i < len(delay) else None


def staircase(t: np.ndarray, m: np.ndarray, step: float = RECORD_STEP) -> tuple[list, list]:
    """The kept new maxima of ``m`` (N,) and their times ``t`` (N,) (module docstring)."""
    ratio: list[float] = []
    delay: list[float] = []
    best = -math.inf
    run_max = np.maximum.accumulate(m)
    new = np.flatnonzero(np.r_[True, run_max[1:] > run_max[:-1]])
    for k in new.tolist():
        v = float(run_max[k])
        if v > best * (1 + step) or not ratio:
            ratio.append(v)
            delay.append(float(t[k]))
            best = v
    return ratio, delay


def detection_keys(
    t: np.ndarray,
    r: np.ndarray,
    level: np.ndarray,
    armed: np.ndarray,
    collision: np.ndarray,
    contact: np.ndarray,
    force: np.ndarray,
    reacted: np.ndarray,
    point_path: np.ndarray | None = None,
    latch_factor: float | None = 1.0,
) -> dict[str, Any]:
    """The module's keys from a run's signals.

    Parameters
    ----------
    t : (N,) [s];  r, level : (N, n) residual and contact level [N·m]
    armed : (N,) bool — detection armed;  collision : (N,) — latched (nonzero)
    contact : (N,) bool — the plant in contact;  force : (N, 3) contact force on the
        robot, world [N];  reacted : (N,) bool — the arm's command no longer the free
        motion's (after the latch, or the hybrid switch; module docstring)
    point_path : (N, 3) world path of the first touching point of the robot [m], or None
    latch_factor : the latch level over the contact level (``collision_factor``); None:
        no single factor (collision behaviour), no ROC keys
    """
    on = np.flatnonzero(contact)
    k0 = int(on[0]) if on.size else len(t)
    out: dict[str, Any] = dict.fromkeys((*ROC_KEYS, *SENSITIVITY_KEYS))
    if latch_factor is not None:
        m = np.where(armed, np.max(np.abs(r) / (latch_factor * level), axis=1), 0.0)
        free = armed.copy()
        free[k0:] = False
        out["residual_free_peak_ratio"] = float(m[free].max()) if np.any(free) else None
        react = np.flatnonzero(reacted)
        out["roc_exact_below_scale"] = float(m[: react[0]].max(initial=0.0)) if react.size else None
        if on.size and np.any(armed[k0:]):
            out["residual_contact_peak_ratio"] = float(m[k0:][armed[k0:]].max())
            ratio, delay = staircase(t[k0:] - t[k0], m[k0:])
            out["crossing_ratio"], out["crossing_delay_s"] = ratio, delay
    if not on.size:
        return out
    latched = np.flatnonzero(collision)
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
