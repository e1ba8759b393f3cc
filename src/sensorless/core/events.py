"""Contact events, one sample at a time: what ``sensorless analyze`` finds over a whole log,
found online with constant work per sample.

An event is an interval in which some ``|r_i|`` is over its contact level, gaps of at most
``merge_gap`` [s] merged. It has a start and end time [s] (first and last flagged sample),
the per-joint peak residual over it (signed, largest magnitude; samples inside merged gaps
count), the isolated link (eq. 8: the last joint over its level at some sample of the event)
and whether the collision level was crossed during it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from sensorless.core.model import FloatArray

MERGE_GAP = 0.1  # s: contacts closer than this are one event (a push that flickers)


@dataclass(frozen=True)
class ContactEvent:
    """One event (module docstring). ``peak_residual`` (n,) [N·m]; ``link`` 1-based."""

    start_s: float
    end_s: float
    peak_residual: tuple[float, ...]
    link: int
    collision: bool

    def to_dict(self) -> dict[str, Any]:
        """The JSON form shared by ``analyze`` and ``monitor`` (times to 0.1 ms, N·m to 1e-3)."""
        return {
            "start_s": round(self.start_s, 4),
            "end_s": round(self.end_s, 4),
            "peak_residual_nm": [round(v, 3) for v in self.peak_residual],
            "link": self.link,
            "collision": self.collision,
        }


class EventTracker:
    """Online :class:`ContactEvent` finder: ``update`` per sample returns the event that
    closed at this sample (its last flagged sample is more than ``merge_gap`` ago) or None;
    :meth:`flush` closes the open one at the end of a log.

    Parameters
    ----------
    n : int — number of joints
    merge_gap : float — longest gap [s] merged into one event
    """

    def __init__(self, n: int, merge_gap: float = MERGE_GAP) -> None:
        self.n = n
        self.merge_gap = float(merge_gap)
        self._open = False
        self._start = self._last = 0.0
        self._peak = np.zeros(n)
        self._pending = np.zeros(n)  # peak since the last flagged sample (a gap, maybe merged)
        self._joints = np.zeros(n, dtype=bool)
        self._collision = False
        self._pending_collision = False

    @staticmethod
    def _signed_max(acc: FloatArray, r: FloatArray) -> None:
        np.copyto(acc, r, where=np.abs(r) > np.abs(acc))

    def _close(self) -> ContactEvent:
        self._open = False
        over = np.flatnonzero(self._joints)
        return ContactEvent(
            start_s=self._start,
            end_s=self._last,
            peak_residual=tuple(float(v) for v in self._peak),
            link=int(over[-1]) + 1 if over.size else 0,
            collision=bool(self._collision),
        )

    def update(
        self,
        t: float,
        r: FloatArray,
        contact: np.ndarray,
        flagged: bool,
        over_collision: bool,
    ) -> ContactEvent | None:
        """Sample at ``t`` [s]: residual ``r`` (n,) [N·m], ``contact`` (n,) bool (over the
        contact level), ``flagged`` = ``contact.any()``, ``over_collision`` (some joint over
        the collision level now)."""
        closed = None
        if self._open and t - self._last > self.merge_gap + 1e-9:
            closed = self._close()
        if flagged:
            if not self._open:
                self._open, self._start = True, t
                self._peak[:] = 0.0
                self._joints[:] = False
                self._collision = False
            else:  # a gap that stays inside the event
                self._signed_max(self._peak, self._pending)
                self._collision |= self._pending_collision
            self._pending[:] = 0.0
            self._pending_collision = False
            self._last = t
            self._signed_max(self._peak, r)
            self._joints |= contact
            self._collision |= over_collision
        elif self._open:
            self._signed_max(self._pending, r)
            self._pending_collision |= over_collision
        return closed

    def flush(self) -> ContactEvent | None:
        """Close the open event, if any (end of a log)."""
        return self._close() if self._open else None
