"""Recorded joint logs (CSV) described by a ``[log]`` TOML table.

``[log]`` keys: ``columns`` (how many every row has), ``time``, ``q``, and either ``current``
[A] or ``torque`` [N·m] — 1-based column numbers —, optional ``qd`` (absent: the velocity is
differentiated from ``q`` over the actual time steps), ``delimiter`` (one character, or
``"whitespace"``: any run of spaces or tabs, leading and trailing ones ignored),
``header_rows``, ``time_unit`` (``"s"`` or ``"ms"``), ``angle_unit`` (``"rad"`` or ``"deg"``),
``sort_time`` (``true``: rows logged out of time order are put in order — how many moved is
reported —, equal time stamps are still refused).

A file is UTF-8 text (a byte-order mark is skipped, CRLF line ends are fine) or the same
compressed with gzip, xz or bzip2 (recognised by its content, not its name).

Nothing is dropped silently: a row with the wrong number of columns, a value that is not a
number or not finite, or a time stamp that does not increase raises :class:`LogError` naming
the file, the row (1-based line number) and the column.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sensorless.config import ConfigError, read_text
from sensorless.core.model import FloatArray
from sensorless.offline.jointlog import JointLog, LogError

TIME_UNITS = {"s": 1.0, "ms": 1e-3}
WHITESPACE = "whitespace"
FORMATS = ("csv", "rosbag")
ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180.0}


@dataclass(frozen=True)
class LogFormat:
    """The ``[log]`` table (see module docstring)."""

    columns: int = 0
    time: int = 0
    q: tuple[int, ...] = ()
    qd: tuple[int, ...] = ()
    current: tuple[int, ...] = ()
    torque: tuple[int, ...] = ()
    delimiter: str = ","
    header_rows: int = 0
    time_unit: str = "s"
    angle_unit: str = "rad"
    sort_time: bool = False
    format: str = "csv"
    topic: str = ""
    effort: str = ""

    def __post_init__(self) -> None:
        if self.format not in FORMATS:
            raise ConfigError(f"log.format must be one of {FORMATS}, got {self.format!r}")
        if self.format == "rosbag":
            self._check_bag()
            return
        for key in ("topic", "effort"):
            if getattr(self, key):
                raise ConfigError(f"log.{key} is for format = 'rosbag', not a CSV log")
        if not self.q or not self.time:
            raise ConfigError("log: a CSV log needs columns, time and q (1-based columns)")
        if self.columns < 2:
            raise ConfigError(f"log.columns must be >= 2, got {self.columns}")
        if bool(self.current) == bool(self.torque):
            raise ConfigError("log: give exactly one of current (A) or torque (N·m) columns")
        n = len(self.q)
        for key in ("qd", "current", "torque"):
            cols = getattr(self, key)
            if cols and len(cols) != n:
                raise ConfigError(f"log.{key} must have {n} columns like log.q, got {len(cols)}")
        for key in ("time", "q", "qd", "current", "torque"):
            cols = getattr(self, key)
            for c in (cols,) if isinstance(cols, int) else cols:
                if not 1 <= c <= self.columns:
                    raise ConfigError(f"log.{key}: column {c} is outside 1..{self.columns}")
        seen: dict[int, str] = {}
        for key in ("time", "q", "qd", "current", "torque"):
            cols = getattr(self, key)
            for c in (cols,) if isinstance(cols, int) else cols:
                if c in seen:
                    raise ConfigError(
                        f"log.{key}: column {c} is also log.{seen[c]}; every signal needs its"
                        " own column"
                    )
                seen[c] = key
        if self.time_unit not in TIME_UNITS:
            raise ConfigError(f"log.time_unit must be one of {sorted(TIME_UNITS)}")
        if self.angle_unit not in ANGLE_UNITS:
            raise ConfigError(f"log.angle_unit must be one of {sorted(ANGLE_UNITS)}")
        if self.header_rows < 0:
            raise ConfigError(f"log.header_rows must be >= 0, got {self.header_rows}")
        if self.delimiter != WHITESPACE and (
            len(self.delimiter) != 1 or self.delimiter in "0123456789.-+eE\n\r"
        ):
            raise ConfigError(
                f"log.delimiter must be one character that cannot be part of a number, or"
                f" {WHITESPACE!r}, got {self.delimiter!r}"
            )

    def _check_bag(self) -> None:
        """``format = "rosbag"``: ``topic`` (sensor_msgs/JointState) and ``effort``; joints
        are matched by name, so no column keys."""
        defaults = LogFormat.__dataclass_fields__
        csv_keys = [
            k
            for k in ("columns", "time", "q", "qd", "current", "torque", "delimiter",
                      "header_rows", "time_unit", "angle_unit", "sort_time")
            if getattr(self, k) != defaults[k].default
        ]  # fmt: skip
        if csv_keys:
            raise ConfigError(
                f"log.{csv_keys[0]} is for CSV logs; a bag's JointState messages name their"
                " joints (matched to the URDF by name), in SI units"
            )
        if not self.topic:
            raise ConfigError('log.topic is needed for format = "rosbag" (e.g. "/joint_states")')
        if self.effort not in ("torque", "current"):
            raise ConfigError(
                f"log.effort must be 'torque' (N·m) or 'current' (A) for a bag, got {self.effort!r}"
            )

    @property
    def effort_is_current(self) -> bool:
        """Whether the log's effort is motor current [A] (else joint torque [N·m])."""
        return bool(self.current) if self.format == "csv" else self.effort == "current"


NUMBER = re.compile(
    r"\s*[+-]?(?:(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|nan|inf|infinity)\s*",
    re.IGNORECASE | re.ASCII,
)  # what numpy reads as a float: no "1_000", no full-width digits (Python's float takes both)


def _fields(line: str, delim: str) -> list[str]:
    return line.split() if delim == WHITESPACE else line.split(delim)


def _locate_bad_value(lines: list[str], first_row: int, delim: str, path: Path) -> LogError:
    for i, line in enumerate(lines):
        for j, field in enumerate(_fields(line, delim)):
            if not NUMBER.fullmatch(field):
                where = f"{path.name}: row {first_row + i}, column {j + 1}"
                return LogError(f"{where}: {field.strip()!r} is not a number")
    return LogError(f"{path.name}: could not parse the numbers")  # pragma: no cover


def read_log(path: str | Path, fmt: LogFormat, joint_names: Sequence[str] = ()) -> JointLog:
    """Read a log: CSV (module docstring: what is checked), or with ``format = "rosbag"`` a
    ROS 1/2 bag or MCAP file (:func:`sensorless.offline.rosbag.read_bag`; ``joint_names``: the
    model's joints, in order)."""
    if fmt.format == "rosbag":
        from sensorless.offline.rosbag import read_bag

        if not joint_names:
            raise ValueError("read_log of a bag needs the model's joint names")
        return read_bag(path, fmt.topic, joint_names, fmt.effort == "current")
    path = Path(path)
    text = read_text(path, LogError, compressed_ok=True)
    lines = text.splitlines()[fmt.header_rows :]
    while lines and not lines[-1].strip():
        lines.pop()  # a trailing newline, not a row
    first_row = fmt.header_rows + 1
    if len(lines) < 2:
        raise LogError(f"{path.name}: needs at least 2 rows, has {len(lines)}")
    d = fmt.delimiter
    want = fmt.columns - 1
    for i, line in enumerate(lines):
        got = len(line.split()) if d == WHITESPACE else line.count(d) + 1
        if got != fmt.columns:
            hint = next(
                (
                    f" (it holds {other!r}: is log.delimiter = {other!r}?)"
                    for other in (";", "\t", ",", " ")
                    if other != d and line.strip().count(other) >= want
                ),
                "",
            )
            raise LogError(
                f"{path.name}: row {first_row + i} has {got} columns, expected {fmt.columns}{hint}"
            )
    try:
        data = np.loadtxt(lines, delimiter=None if d == WHITESPACE else d, dtype=float, ndmin=2)
    except ValueError:
        raise _locate_bad_value(lines, first_row, d, path) from None
    bad = np.argwhere(~np.isfinite(data))
    if bad.size:
        i, j = bad[0]
        raise LogError(
            f"{path.name}: row {first_row + i}, column {j + 1} is {data[i, j]} (not finite)"
        )
    rows = np.arange(first_row, first_row + len(data))
    t = data[:, fmt.time - 1] * TIME_UNITS[fmt.time_unit]
    moved = 0
    if fmt.sort_time:
        order = np.argsort(t, kind="stable")
        moved = int(np.count_nonzero(order != np.arange(len(t))))
        data, rows, t = data[order], rows[order], t[order]
    steps = np.diff(t)
    if np.any(steps <= 0):
        i = int(np.argmax(steps <= 0)) + 1
        repair = "" if fmt.sort_time else " (log.sort_time = true puts rows in time order)"
        if steps[i - 1] == 0:
            raise LogError(
                f"{path.name}: row {rows[i]}, column {fmt.time}: time {float(t[i])!r} s repeats"
                f" row {rows[i - 1]}'s: two samples at one time"
            )
        raise LogError(
            f"{path.name}: row {rows[i]}, column {fmt.time}: time {float(t[i])!r} s does not"
            f" increase (previous {float(t[i - 1])!r} s){repair}"
        )

    def cols(c: tuple[int, ...]) -> FloatArray:
        return data[:, [k - 1 for k in c]]

    angle = ANGLE_UNITS[fmt.angle_unit]
    q = cols(fmt.q) * angle
    if fmt.qd:
        qd = cols(fmt.qd) * angle
    else:  # backward difference over the actual steps; first sample copies the second
        qd = np.empty_like(q)
        qd[1:] = np.diff(q, axis=0) / steps[:, None]
        qd[0] = qd[1]
    return JointLog(
        path=path,
        t=t - t[0],
        q=q,
        qd=qd,
        effort=cols(fmt.current or fmt.torque),
        effort_is_current=bool(fmt.current),
        qd_measured=bool(fmt.qd),
        first_row=first_row,
        rows=rows,
        rows_moved=moved,
    )
