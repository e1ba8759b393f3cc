"""Log reading: units, time base, differentiation, and errors that name row and column."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sensorless.offline.jointlog import LogError
from sensorless.offline.logfile import LogFormat, read_log

FMT = LogFormat(columns=5, time=1, q=(2, 3), current=(4, 5))


def _write(tmp_path: Path, rows: list[str]) -> Path:
    p = tmp_path / "log.csv"
    p.write_text("\n".join(rows) + "\n", encoding="utf-8")
    return p


def test_reads_non_uniform_times_and_differentiates(tmp_path: Path) -> None:
    t = np.array([100.0, 100.01, 100.022, 100.032, 100.05])
    q1 = 0.5 * t**2  # q̇ = t: the backward difference over the real steps is exact at midpoints
    rows = [f"{a},{b},{2.0},{0.1},{0.2}" for a, b in zip(t, q1, strict=True)]
    log = read_log(_write(tmp_path, rows), FMT)
    np.testing.assert_allclose(log.t, t - t[0], atol=1e-12)
    mid = 0.5 * (t[1:] + t[:-1])
    np.testing.assert_allclose(log.qd[1:, 0], mid, rtol=1e-9)
    assert not log.qd_measured and log.effort_is_current
    np.testing.assert_allclose(log.effort[:, 1], 0.2)


def test_degrees_and_milliseconds(tmp_path: Path) -> None:
    fmt = LogFormat(columns=3, time=1, q=(2,), torque=(3,), time_unit="ms", angle_unit="deg")
    log = read_log(_write(tmp_path, ["0,180,1", "10,90,1"]), fmt)
    np.testing.assert_allclose(log.t, [0.0, 0.01])
    np.testing.assert_allclose(log.q[:, 0], [np.pi, np.pi / 2])


@pytest.mark.parametrize(
    ("rows", "message"),
    [
        (["0,1,2,3,4", "1,1,2,3"], "row 2 has 4 columns, expected 5"),
        (["0,1,2,3,4", "1,1,nan,3,4"], "row 2, column 3 is nan"),
        (["0,1,2,3,4", "1,1,x,3,4"], "row 2, column 3: 'x' is not a number"),
        (["0,1,2,3,4", "1,1,2,3,4", "1,1,2,3,4"], "row 3, column 1: time 1.0 s repeats row 2's"),
        (
            ["0,1,2,3,4", "2,1,2,3,4", "1,1,2,3,4"],
            r"row 3, column 1: time 1.0 s does not increase"
            r" \(previous 2.0 s\) \(log.sort_time = true puts rows in time order\)",
        ),
        (["0,1,2,3,4"], "needs at least 2 rows"),
    ],
)
def test_bad_logs_name_row_and_column(tmp_path: Path, rows: list[str], message: str) -> None:
    with pytest.raises(LogError, match=message):
        read_log(_write(tmp_path, rows), FMT)


def test_bad_formats() -> None:
    from sensorless.config import ConfigError

    with pytest.raises(ConfigError, match="exactly one of current"):
        LogFormat(columns=5, time=1, q=(2, 3))
    with pytest.raises(ConfigError, match=r"log\.qd must have 2 columns"):
        LogFormat(columns=5, time=1, q=(2, 3), qd=(4,), torque=(4, 5))


ROWS = ["0.00,0.10,0.20,1.0,2.0", "0.01,0.11,0.21,1.1,2.1", "0.02,0.12,0.22,1.2,2.2"]


def test_whitespace_delimited_with_trailing_spaces(tmp_path: Path) -> None:
    fmt = LogFormat(columns=5, time=1, q=(2, 3), current=(4, 5), delimiter="whitespace")
    rows = ["  " + r.replace(",", " \t ") + "   " for r in ROWS]
    log = read_log(_write(tmp_path, rows), fmt)
    ref = read_log(_write(tmp_path, ROWS), FMT)
    np.testing.assert_array_equal(log.q, ref.q)
    np.testing.assert_array_equal(log.effort, ref.effort)
    with pytest.raises(LogError, match="row 2 has 4 columns, expected 5"):
        read_log(_write(tmp_path, [rows[0], "0.01 0.11 0.21 1.1", rows[2]]), fmt)


@pytest.mark.parametrize("kind", ["gzip", "xz", "bz2"])
def test_compressed_logs_are_read_by_content(tmp_path: Path, kind: str) -> None:
    import bz2
    import gzip
    import lzma

    compress = {"gzip": gzip.compress, "xz": lzma.compress, "bz2": bz2.compress}[kind]
    p = tmp_path / "log.dat"  # no telling suffix: the content says what it is
    p.write_bytes(compress(("\n".join(ROWS) + "\n").encode()))
    ref = read_log(_write(tmp_path, ROWS), FMT)
    np.testing.assert_array_equal(read_log(p, FMT).q, ref.q)


def test_sort_time_repairs_order_and_reports_it(tmp_path: Path) -> None:
    fmt = LogFormat(columns=5, time=1, q=(2, 3), current=(4, 5), sort_time=True)
    shuffled = [ROWS[0], ROWS[2], ROWS[1]]
    log = read_log(_write(tmp_path, shuffled), fmt)
    ref = read_log(_write(tmp_path, ROWS), FMT)
    np.testing.assert_array_equal(log.q, ref.q)
    assert log.rows_moved == 2 and [log.row(k) for k in range(3)] == [1, 3, 2]
    with pytest.raises(LogError, match=r"row 3, column 1: time 0\.01 s repeats row 2's"):
        read_log(_write(tmp_path, [ROWS[0], ROWS[1], ROWS[1]]), fmt)
