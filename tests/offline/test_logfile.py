"""Log reading: units, time base, differentiation, and errors that name row and column."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sensorless.offline.logfile import LogError, LogFormat, read_log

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
        (["0,1,2,3,4", "1,1,2,3,4", "1,1,2,3,4"], "row 3, column 1: time 1.0 s does not increase"),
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
