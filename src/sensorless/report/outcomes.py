"""What a collision did to the obstacle (a person's hand, say): forces, impulse, the stop.

Computed from a run's log (plant truth: MuJoCo's contact force on the robot), as a safety
engineer assesses a reaction against ISO/TS 15066: the transient peak, the quasi-static
clamping force, the impulse, how long contact lasted, how fast the arm stopped and how far
it backed off. Every force is the norm of the total contact force [N].

Reference values drawn by the figures (ISO/TS 15066:2016, Table A.2, hand and fingers):
140 N quasi-static, 280 N transient (twice the quasi-static value).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sensorless.core.model import FloatArray

ISO_TS_15066_HAND_N = {"quasi_static": 140.0, "transient": 280.0}
FIRST_PEAK_WINDOW = 0.03  # s after contact onset: the impact before any reaction acts
CLAMP_WINDOW = (0.5, 1.0)  # s after contact onset: the quasi-static clamping force
STOPPED_SPEED = 0.01  # rad/s: ‖q̇‖ below this is standstill


def outcomes(
    t: FloatArray,
    force: FloatArray,
    qd: FloatArray,
    latch_s: float | None,
    point_path: FloatArray | None = None,
) -> dict[str, Any]:
    """Outcome metrics of one run.

    Parameters
    ----------
    t : (N,) sample times [s]
    force : (N, 3) total contact force on the robot, world [N]
    qd : (N, n) joint velocities [rad/s]
    latch_s : time the collision latched [s] (None: never)
    point_path : (N, 3), optional — world position [m] of the robot's point that touched
        first, over the whole run (for ``retraction_m``)

    Returns (``None`` where undefined: no contact, no latch, no standstill)
    -------
    peak_contact_force_n, first_peak_n (within ``FIRST_PEAK_WINDOW`` of the onset),
    clamp_force_n (mean over ``CLAMP_WINDOW`` after the onset; ``None`` if the run ends
    before), impulse_ns (∫‖F‖ dt), contact_duration_s (time in contact), contact_onset_s,
    time_to_stop_s (latch → ‖q̇‖ < ``STOPPED_SPEED`` to the end of the run), retraction_m
    (how far the first
    touching point moved back against its approach direction after the latch, at most)
    """
    f = np.linalg.norm(force, axis=1)
    touching = np.flatnonzero(f > 0.0)
    out: dict[str, Any] = dict.fromkeys(
        ("peak_contact_force_n", "first_peak_n", "clamp_force_n", "impulse_ns",
         "contact_duration_s", "contact_onset_s", "time_to_stop_s", "retraction_m"),
    )  # fmt: skip
    if touching.size == 0:
        return out
    dt = np.diff(t, append=t[-1])
    k0 = int(touching[0])
    onset = float(t[k0])
    first = (t >= onset) & (t <= onset + FIRST_PEAK_WINDOW)
    out["contact_onset_s"] = onset
    out["peak_contact_force_n"] = float(f.max())
    out["first_peak_n"] = float(f[first].max())
    lo, hi = onset + CLAMP_WINDOW[0], onset + CLAMP_WINDOW[1]
    if t[-1] >= hi:
        window = (t >= lo) & (t <= hi)
        out["clamp_force_n"] = float(f[window].mean())
    out["impulse_ns"] = float(np.sum(f[:-1] * np.diff(t)))
    out["contact_duration_s"] = float(np.sum(dt[f > 0.0]))
    if latch_s is not None:
        after = t >= latch_s
        moving = np.flatnonzero(after & (np.linalg.norm(qd, axis=1) >= STOPPED_SPEED))
        k_end = int(moving[-1]) + 1 if moving.size else int(np.argmax(after))
        # at rest from then to the end of the run (never: None)
        out["time_to_stop_s"] = float(t[k_end] - latch_s) if k_end < len(t) else None
        if point_path is not None and k0 > 0:
            approach = point_path[k0] - point_path[max(k0 - 10, 0)]
            norm = float(np.linalg.norm(approach))
            if norm > 0.0:
                u = approach / norm
                back = -(point_path[after] - point_path[k0]) @ u
                out["retraction_m"] = float(max(back.max(), 0.0))
    return out


def first_touch_path(log: Any, model: Any) -> FloatArray | None:
    """World path (N, 3) [m] of the robot's point that touched first, through the whole
    run (the model's kinematics); None without contact or without kinematics."""
    touching = np.flatnonzero(log.contact_link > 0)
    placement = getattr(model, "joint_placement", None)
    if not touching.size or placement is None:
        return None
    k0 = int(touching[0])
    joint = model.joint_names[int(log.contact_link[k0]) - 1]
    local = placement(log.q[k0], joint).actInv(log.contact_point[k0])
    return np.array([placement(q, joint).act(local) for q in log.q])


def run_outcomes(log: Any, model: Any, reaction: str) -> dict[str, Any]:
    """:func:`outcomes` of a simulated run (``sensorless.sim.runner.RunLog``) on ``model``,
    with ``reaction`` (the strategy's name) and the ISO/TS 15066 hand values beside them.
    The first touching point is followed with the model's kinematics when it has them."""

    latched = np.flatnonzero(log.collision > 0)
    latch_s = float(log.t[latched[0]]) if latched.size else None
    out = outcomes(log.t, log.contact_force, log.qd, latch_s, first_touch_path(log, model))
    out["reaction"] = reaction
    out["iso_ts_15066_hand_quasi_static_n"] = ISO_TS_15066_HAND_N["quasi_static"]
    out["iso_ts_15066_hand_transient_n"] = ISO_TS_15066_HAND_N["transient"]
    return out
