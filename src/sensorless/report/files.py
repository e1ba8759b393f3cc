"""Run-log CSV, summary JSON and figures, written atomically (temporary name, then rename).

Imports neither the simulator nor the offline analysis: both write through it."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

if TYPE_CHECKING:  # matplotlib is an extra: needed only by who writes figures
    from matplotlib.figure import Figure


class ColumnLog(Protocol):
    """A run log that flattens to named columns (``RunLog``)."""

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


def save_figures(figs: dict[str, Figure], out: Path) -> list[Path]:
    """Write each figure as ``out/name`` (atomically: temporary name, then rename)."""
    paths = []
    for name, f in figs.items():
        path = out / name
        tmp = path.with_suffix(".partial.png")
        f.savefig(tmp, dpi=110)  # a pyplot-free Figure: nothing to close
        tmp.replace(path)
        paths.append(path)
    return paths
