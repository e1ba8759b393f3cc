"""What every log reader returns — a :class:`JointLog` in SI units — and the error every
reader raises, :class:`LogError` (CSV: :mod:`sensorless.offline.logfile`; ROS bags:
:mod:`sensorless.offline.rosbag`)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sensorless.config import InputError
from sensorless.core.model import FloatArray


class LogError(InputError):
    """A log file does not match its format; the message names the row and column."""


@dataclass(frozen=True)
class JointLog:
    """One log in SI units. ``t`` (N,) [s] from the first sample; ``q``, ``qd`` (N, n)
    [rad], [rad/s]; ``effort`` (N, n) — motor current [A] or joint torque [N·m] as
    ``effort_is_current`` says; ``qd_measured``: whether ``qd`` came from the log."""

    path: Path
    t: FloatArray
    q: FloatArray
    qd: FloatArray
    effort: FloatArray
    effort_is_current: bool
    qd_measured: bool
    first_row: int = 1
    """1-based line of the file that holds the first row read."""
    rows: np.ndarray | None = None
    """(N,) 1-based line of the file of each sample (they differ from ``first_row + k`` once
    ``sort_time`` moved rows); see :meth:`row`."""
    rows_moved: int = 0
    """How many rows ``sort_time`` moved."""

    def row(self, k: int) -> int:
        """The file line of sample ``k``."""
        return int(self.rows[k]) if self.rows is not None else self.first_row + k
