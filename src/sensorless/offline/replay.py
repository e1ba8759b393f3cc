"""Replay a recorded log through :class:`~sensorless.core.monitor.CollisionMonitor`, sample by
sample, exactly as a live robot would feed it (``sensorless monitor``).

Sample ``k`` gives the monitor ``t_k``, ``q_k``, ``q̇_k`` and the torque applied since the
previous sample, ``τ_{k−1}`` (the convention of :func:`sensorless.core.batch.residual_batch`),
so its residual and events are those of ``sensorless analyze`` on the same log. Rows that
are sensor faults (:func:`sensorless.core.faults.log_faults`, as ``analyze`` finds them) are
reported as ``{"type": "sensor_fault", …}`` and not fed, as ``analyze`` skips them; the
monitor itself also checks every sample against the robot's limits.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sensorless.core.monitor import CollisionMonitor
from sensorless.core.pinocchio_model import PinocchioModel
from sensorless.core.thresholds import StateLevels, StateThresholds
from sensorless.offline.robot import RobotFile
from sensorless.offline.signals import check_log, sensor_limits, time_gap
from sensorless.offline.thresholds_file import ThresholdsFile, check_gains


@dataclass(frozen=True)
class ReplayCost:
    """Per-sample cost of :meth:`CollisionMonitor.step` [µs]: median, 99th percentile, max."""

    samples: int
    median_us: float
    p99_us: float
    max_us: float


def monitor_for(
    cfg: RobotFile,
    th: StateThresholds,
    period: float,
    K: np.ndarray | None = None,
    model: PinocchioModel | None = None,
) -> CollisionMonitor:
    """The live-robot monitor of a robot file and its calibrated thresholds, checking every
    sample against the robot's limits; gains ``K`` (n,) [1/s], default the robot's or the
    rule's for ``period`` [s]; ``model``: the robot file's, if the caller has built it."""
    model = cfg.build_model() if model is None else model
    if K is None:
        K = cfg.gains(np.array([0.0, period]), model.n)
    return CollisionMonitor(
        model,
        K,
        StateLevels(th, model),
        period,
        limits=sensor_limits(model),
    )


def replay(
    cfg: RobotFile,
    th: StateThresholds,
    path: str | Path,
    costs: list[float] | None = None,
    calibrated: ThresholdsFile | None = None,
) -> Iterator[dict[str, Any]]:
    """Yield one JSON-ready dict per event as it happens (first, ``{"type": "warning", …}``
    for what ``analyze`` warns of in the log itself: a time gap): ``{"type": "collision",
    …}`` when a collision latches, ``{"type": "event", …}`` (the fields of ``analyze``'s
    events) when a contact event closes — the latch is then recovered, as an operator would
    once the contact is gone. ``costs`` (if given) receives each step's wall time [s];
    ``calibrated``: the thresholds file, whose gains and rate the log's must be."""
    model = cfg.build_model()  # once: the joint names, the monitor, the fault bounds
    checked = check_log(cfg, model, path)  # the check analyze makes: one for both
    log, tau = checked.log, checked.tau
    mon = monitor_for(cfg, th, checked.step, checked.K, model)
    if calibrated is not None:
        check_gains(Path(path).name, mon.observer.K, calibrated, checked.step)
    faults = dict(checked.faults)
    gap = time_gap(log)
    if gap is not None:  # as analyze warns of it
        yield {
            "type": "warning",
            "code": "time_gap",
            "message": f"{gap}: the residual across it is unreliable",
        }
    latched = False
    tau_prev: np.ndarray | None = None  # the torque of the last valid row
    for k in range(len(log.t)):
        if k in faults:
            yield _fault_line(log.row(k), float(log.t[k]), faults[k])
            continue
        t0 = time.perf_counter()
        rec = mon.step(
            float(log.t[k]), log.q[k], log.qd[k], tau[k] if tau_prev is None else tau_prev
        )
        if costs is not None:
            costs.append(time.perf_counter() - t0)
        if rec.fault is not None:  # what the monitor's own check refused (none expected)
            yield _fault_line(log.row(k), float(log.t[k]), rec.fault)
            mon.recover(float(log.t[k]), "replay: sensor fault reported")
            continue
        tau_prev = tau[k]
        if rec.collision and not latched:  # the latch of this sample
            c = mon.last_collision
            assert c is not None  # this sample latched it
            yield {
                "type": "collision",
                "t_s": round(c.t_s, 4),
                "joints": list(c.joints),
                "link": c.link,
            }
        latched = rec.collision
        if rec.event is not None:
            yield {"type": "event", **rec.event.to_dict()}
            # as an operator would once the contact is gone (libfranka: explicit recovery)
            mon.recover(float(log.t[k]), "replay: the contact event closed")
            latched = False
    last = mon.finish()
    if last is not None:
        yield {"type": "event", **last.to_dict()}


def _fault_line(row: int, t: float, message: str) -> dict[str, Any]:
    return {"type": "sensor_fault", "row": row, "t_s": round(t, 4), "message": message}


def cost_of(costs: list[float]) -> ReplayCost:
    """Summary of per-step wall times [s] (zeros if no step ran)."""
    if not costs:
        return ReplayCost(0, 0.0, 0.0, 0.0)
    us = np.asarray(costs) * 1e6
    return ReplayCost(len(us), float(np.median(us)), float(np.percentile(us, 99)), float(us.max()))
