"""Replay a recorded log through :class:`~sensorless.core.monitor.CollisionMonitor`, sample by
sample, exactly as a live robot would feed it (``sensorless monitor``).

Sample ``k`` gives the monitor ``t_k``, ``q_k``, ``q̇_k`` and the torque applied since the
previous sample, ``τ_{k−1}`` (the convention of :func:`sensorless.core.batch.residual_batch`),
so its residual and events are those of ``sensorless analyze`` on the same log.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sensorless.config import ConfigError
from sensorless.core.monitor import CollisionMonitor
from sensorless.core.thresholds import StateThresholds, TwoLevelDetector
from sensorless.offline.logfile import read_log
from sensorless.offline.robot import RobotConfig


@dataclass(frozen=True)
class ReplayCost:
    """Per-sample cost of :meth:`CollisionMonitor.step` [µs]: median, 99th percentile, max."""

    samples: int
    median_us: float
    p99_us: float
    max_us: float


def monitor_for(cfg: RobotConfig, th: StateThresholds, period: float) -> CollisionMonitor:
    """The live-robot monitor of a robot file and its calibrated thresholds."""
    model = cfg.build_model()
    return CollisionMonitor(model, np.asarray(cfg.observer.K), TwoLevelDetector(th), period)


def replay(
    cfg: RobotConfig, th: StateThresholds, path: str | Path, costs: list[float] | None = None
) -> Iterator[dict[str, Any]]:
    """Yield one JSON-ready dict per event as it happens: ``{"type": "collision", …}`` when a
    collision latches, ``{"type": "event", …}`` (the fields of ``analyze``'s events) when a
    contact event closes — the latch is then recovered, as an operator would once the contact
    is gone. ``costs`` (if given) receives each step's wall time [s]."""
    log = read_log(path, cfg.log)
    period = float(np.median(np.diff(log.t))) if len(log.t) > 1 else 1.0
    mon = monitor_for(cfg, th, period)  # builds the model: the joint counts are checked
    if log.q.shape[1] != mon.n:
        raise ConfigError(f"log.q has {log.q.shape[1]} columns, the model {mon.n} joints")
    tau = cfg.torque_from(log.effort) if log.effort_is_current else log.effort
    latched = False
    for k in range(len(log.t)):
        t0 = time.perf_counter()
        rec = mon.step(float(log.t[k]), log.q[k], log.qd[k], tau[k - 1] if k else tau[0])
        if costs is not None:
            costs.append(time.perf_counter() - t0)
        if rec.collision and not latched:  # the latch of this sample
            c = mon.collisions[-1]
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


def cost_of(costs: list[float]) -> ReplayCost:
    """Summary of per-step wall times [s]."""
    us = np.asarray(costs) * 1e6
    return ReplayCost(len(us), float(np.median(us)), float(np.percentile(us, 99)), float(us.max()))
