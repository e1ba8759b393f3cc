"""Run-log CSV and summary JSON, written atomically (temporary name, then rename)."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Protocol

import numpy as np


class ColumnLog(Protocol):
    """A run log that flattens to named columns (``RunLog``, ``ArmRunLog``)."""

    def columns(self) -> dict[str, np.ndarray]: ...


def _atomic_write_text(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".partial")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def write_log_csv(log: ColumnLog, path: Path) -> None:
    """All columns of ``log`` as CSV with a header row (see :meth:`RunLog.columns`)."""
    write_columns_csv(log.columns(), path)


def write_columns_csv(cols: dict[str, np.ndarray], path: Path) -> None:
    """Named columns of equal length as CSV with a header row."""
    data = np.column_stack([np.asarray(c, dtype=float) for c in cols.values()])
    tmp = path.with_name(path.name + ".partial")
    np.savetxt(tmp, data, delimiter=",", header=",".join(cols), comments="", fmt="%.10g")
    os.replace(tmp, path)


def write_summary(summary: dict[str, Any], path: Path) -> None:
    """``summary`` as indented JSON."""
    _atomic_write_text(path, json.dumps(summary, indent=2) + "\n")
