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

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from sensorless.core.filters import SlidingMax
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
    """Phase machine driven by the collision flags and measured joint motion.

    A latched collision moves FREE → COLLISION. In COLLISION the arm keeps its free-motion
    controller until it is quasi-static; then, if some residual is still over its contact
    level (the contact persists) the phase becomes HYBRID, otherwise it goes back to FREE
    (a transient, or a contact that was lost) and :attr:`cleared` is set for that sample, so
    that the owner (:class:`~sensorless.core.monitor.CollisionMonitor`) recovers its latch
    explicitly and records why. HYBRID is kept until :meth:`reset`.

    The quasi-static window holds ``round(dwell / period) + 1`` samples (it spans ``Δt``)
    as two sliding maxima (of ``q`` and ``−q``): constant work per sample.

    Parameters
    ----------
    config : SupervisorConfig
    n : int — number of joints
    period : float — control period ``T_s`` [s]
    """

    def __init__(self, config: SupervisorConfig, n: int, period: float) -> None:
        self.config = config
        self.n = n
        self.period = check_scalar("Supervisor period", period, "s")
        self.window = round(config.dwell / period) + 1
        self._q_max = SlidingMax(self.window, (n,))
        self._q_neg_max = SlidingMax(self.window, (n,))
        self.reset()

    def reset(self) -> None:
        """Back to free motion."""
        self.phase = Phase.FREE
        self.cleared = False
        self._samples = 0
        self._slow_since: float | None = None
        self._q_max.reset()
        self._q_neg_max.reset()

    def _quasi_static(self, t: float, q: FloatArray, qd: FloatArray) -> bool:
        cfg = self.config
        if cfg.test == "velocity":
            if float(np.linalg.norm(qd)) >= cfg.v_thres:
                self._slow_since = None
                return False
            if self._slow_since is None:
                self._slow_since = t
            return t - self._slow_since >= cfg.dwell - 1e-12
        hi = self._q_max.update(q)
        lo_neg = self._q_neg_max.update(-q)
        self._samples += 1
        if self._samples < self.window:
            return False  # window does not yet span Δt
        return float(np.linalg.norm(hi + lo_neg)) <= cfg.v_thres * cfg.dwell  # max q − min q

    def update(
        self, t: float, q: FloatArray, qd: FloatArray, collision: bool, contact: bool
    ) -> Phase:
        """Phase for this sample's control at time ``t`` [s] from measured ``q`` (n,) [rad],
        ``qd`` (n,) [rad/s], whether a collision is latched and whether some residual is
        over its contact level now."""
        self.cleared = False
        if self.phase is Phase.FREE and collision:
            self.phase = Phase.COLLISION
        elif self.phase is Phase.COLLISION and self._quasi_static(t, q, qd):
            if contact:
                self.phase = Phase.HYBRID
            else:  # at rest with every residual back under its level: no contact to keep
                self.reset()
                self.cleared = True
        return self.phase
