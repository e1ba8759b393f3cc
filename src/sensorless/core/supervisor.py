"""Supervisor: free motion → collision detected → quasi-static wait → hybrid control.

The paper (Sect. V) switches to the hybrid law once ``‖q̇‖ < v_thres`` has held for ``Δt``.
With quantized encoders and velocity by differentiation, a position loop at rest in contact
dithers between neighbouring counts: each count change makes the differentiated velocity
jump by ``Δq / T_s`` (π/4096 rad in 1 ms is 0.77 rad/s), so the literal test never holds
for 0.175 s and the switch never comes.

The default test (``"displacement"``) therefore asks for the same thing over the window
instead of at every sample: the arm is quasi-static when, over the last ``Δt``, every
joint stayed inside a box whose diagonal is at most ``v_thres · Δt`` —
``‖max_w q − min_w q‖ ≤ v_thres Δt``. A motion at constant speed ``v`` passes exactly when
``v < v_thres`` (the paper's condition), any motion that passes has mean speed below
``v_thres`` over every sub-window that spans the whole excursion, and a one-count dither
(``‖Δq‖`` = 1.7e-3 rad for the paper's encoders, below 0.015 · 0.175 = 2.6e-3 rad) passes
because it is not motion. ``"velocity"`` keeps the paper's literal test.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from sensorless.core.detection import Detection
from sensorless.core.model import FloatArray, check_scalar


class Phase(IntEnum):
    """Supervisor phase; the integer is what run logs store."""

    FREE = 0
    COLLISION = 1
    HYBRID = 2


QUASI_STATIC_TESTS = ("displacement", "velocity")


@dataclass(frozen=True)
class SupervisorConfig:
    """Switching rule.

    Attributes
    ----------
    v_thres : float — quasi-static speed bound [rad/s], ``> 0`` (paper: 0.015)
    dwell : float — how long it must hold, ``Δt`` [s], ``> 0`` (paper: 0.175)
    test : str — ``"displacement"`` (robust to dither, default) or ``"velocity"`` (literal)
    """

    v_thres: float = 0.015
    dwell: float = 0.175
    test: str = "displacement"

    def __post_init__(self) -> None:
        check_scalar("SupervisorConfig.v_thres", self.v_thres, "rad/s")
        check_scalar("SupervisorConfig.dwell", self.dwell, "s")
        if self.test not in QUASI_STATIC_TESTS:
            raise ValueError(
                f"SupervisorConfig.test must be one of {QUASI_STATIC_TESTS}, got {self.test!r}"
            )


class Supervisor:
    """Phase machine driven by detections and measured joint motion.

    A detection moves FREE → COLLISION. In COLLISION the arm keeps its free-motion
    controller until it is quasi-static; then, if a residual is still over threshold (the
    contact persists) the phase becomes HYBRID, otherwise the episode is cleared back to FREE
    (a transient, or a contact that was lost). HYBRID is kept until ``reset``.

    ``update(t, q, qd, detection)`` returns the phase to use for this sample's control.
    Attributes ``detection_time``, ``switch_time`` and ``isolated_link`` record the events.
    """

    def __init__(self, config: SupervisorConfig) -> None:
        self.config = config
        self.reset()

    def reset(self) -> None:
        """Back to free motion, forgetting all events."""
        self.phase = Phase.FREE
        self.detection_time: float | None = None
        self.switch_time: float | None = None
        self.isolated_link = 0
        self._window: deque[tuple[float, FloatArray]] = deque()
        self._slow_since: float | None = None

    def _quasi_static(self, t: float, q: FloatArray, qd: FloatArray) -> bool:
        cfg = self.config
        if cfg.test == "velocity":
            if float(np.linalg.norm(qd)) >= cfg.v_thres:
                self._slow_since = None
                return False
            if self._slow_since is None:
                self._slow_since = t
            return t - self._slow_since >= cfg.dwell - 1e-12
        self._window.append((t, q.copy()))
        while t - self._window[0][0] > cfg.dwell + 1e-12:
            self._window.popleft()
        if t - self._window[0][0] < cfg.dwell - 1e-12:
            return False  # window does not yet span Δt
        qs = np.array([w[1] for w in self._window])
        return float(np.linalg.norm(qs.max(axis=0) - qs.min(axis=0))) <= cfg.v_thres * cfg.dwell

    def update(self, t: float, q: FloatArray, qd: FloatArray, detection: Detection) -> Phase:
        """Advance at time ``t`` [s] with measured ``q`` (n,) [rad], ``qd`` (n,) [rad/s]."""
        if self.phase is Phase.FREE and detection.collided:
            self.phase = Phase.COLLISION
            self.detection_time = t
            self.isolated_link = detection.link
        elif self.phase is Phase.COLLISION:
            if detection.collided:
                self.isolated_link = max(self.isolated_link, detection.link)
            if self._quasi_static(t, q, qd):
                if detection.collided:
                    self.phase = Phase.HYBRID
                    self.switch_time = t
                else:
                    # at rest with every residual back under threshold: no contact to keep
                    self.reset()
        return self.phase
