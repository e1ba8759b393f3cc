"""`sensorless calibrate` and `sensorless analyze` on the UR10e files as they are."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

# its module fixtures are expensive runs: one worker runs the whole module (make test: xdist)
pytestmark = pytest.mark.xdist_group("cli_offline")

EX = Path(__file__).resolve().parents[2] / "examples" / "ur10e"
DATA = EX / "data"
CAL = [  # fold A of test_ur10e.py
    "static_pose_p1.csv",
    "static_pose_p2.csv",
    "static_pose_p3.csv",
    "moving_20_02_05-20sec_12harm.csv",
    "moving_20_02_06-20sec_10harm.csv",
]


def _cli(*args: str | Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "sensorless.cli", *map(str, args)],
        capture_output=True,
        text=True,
        check=False,
    )


@pytest.fixture(scope="module")
def thresholds(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("cal")
    th = out / "thresholds.toml"
    p = _cli(
        "calibrate", "--robot", EX / "robot.toml", *[DATA / f for f in CAL], "--out", th,
        "--report", out / "report", "--holdout", DATA / "static_pose_p4.csv",
        DATA / "moving_20_02_12-50sec_12harm.csv", "--contact", DATA / "collision_push_pose_1.csv",
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    report = json.loads((out / "report" / "summary.json").read_text())
    assert (out / "report" / "roc.png").stat().st_size > 1000
    rows = {row["margin"]: row for row in report["roc"]}
    assert rows[2.0]["false_alarm_s_state"] == 0.0 and rows[2.0]["events_state"] == 4
    assert all(row["events_state"] == 4 for row in report["roc"] if row["margin"] >= 1.0)
    return th


def test_analyze_push_log(thresholds: Path, tmp_path: Path) -> None:
    p = _cli(
        "analyze", "--robot", EX / "robot.toml", "--thresholds", thresholds,
        DATA / "collision_push_pose_1.csv", "--out", tmp_path,
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    s = json.loads((tmp_path / "summary.json").read_text())
    assert len(s["events"]) == 4
    for e in s["events"]:
        assert set(e) >= {"start_s", "end_s", "peak_residual_nm", "link"}
        assert len(e["peak_residual_nm"]) == 6
    assert s["collision_latched_at_s"] is not None
    for f in ("residuals.csv", "residuals.png", "torques.png"):
        assert (tmp_path / f).stat().st_size > 1000


def test_bad_log_fails_cleanly(thresholds: Path, tmp_path: Path) -> None:
    rows = (DATA / "static_pose_p1.csv").read_text().splitlines()[:50]
    rows[20] = ",".join(rows[20].split(",")[:-1])  # a row missing its last column
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(rows) + "\n")
    out = tmp_path / "out"
    p = _cli("analyze", "--robot", EX / "robot.toml", "--thresholds", thresholds, bad, "--out", out)
    assert p.returncode == 2
    assert "bad.csv: row 21 has 30 columns, expected 31" in p.stderr
    assert not (out / "summary.json").exists()


def test_thresholds_must_match_the_observer(thresholds: Path, tmp_path: Path) -> None:
    other = tmp_path / "t.toml"
    other.write_text(thresholds.read_text().replace("observer_K = [10.0,", "observer_K = [20.0,"))
    p = _cli(
        "analyze", "--robot", EX / "robot.toml", "--thresholds", other,
        DATA / "static_pose_p1.csv", "--out", tmp_path / "o",
    )  # fmt: skip
    assert p.returncode == 2 and "calibrate again" in p.stderr


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("--out", "{tmp}"), "is a folder, expected a file name"),
        (("--out", "{log}"), "would overwrite an input file"),
        (("--out", "{tmp}/t.toml", "--margin", "-1"), "argument --margin: expected a number > 0"),
        (("--out", "{tmp}/t.toml", "--collision-factor", "1"), "expected a number > 1"),
        (("--out", "{tmp}/t.toml", "--report", "{file}"), "--report .*is a file"),
    ],
)
def test_calibrate_refuses_bad_outputs_before_writing(tmp_path: Path, args, message: str) -> None:
    import re

    (tmp_path / "file.txt").write_text("not a folder")
    fill = {"tmp": tmp_path, "log": DATA / CAL[0], "file": tmp_path / "file.txt"}
    argv = [a.format(**fill) for a in args]
    p = _cli("calibrate", "--robot", EX / "robot.toml", DATA / CAL[0], *argv)
    assert p.returncode == 2 and re.search(message, p.stderr), p.stderr
    assert "Traceback" not in p.stderr
    assert sorted(x.name for x in tmp_path.iterdir()) == ["file.txt"]  # nothing written


def test_calibrate_creates_the_folder_of_its_output(tmp_path: Path) -> None:
    out = tmp_path / "out" / "ur10e" / "thresholds.toml"  # as in the README, on a fresh clone
    p = _cli("calibrate", "--robot", EX / "robot.toml", DATA / CAL[0], "--out", out)
    assert p.returncode == 0, p.stderr
    assert out.is_file() and not list(out.parent.glob("*.partial"))


def test_thresholds_of_another_robot_are_refused(thresholds: Path, tmp_path: Path) -> None:
    other = tmp_path / "other.toml"
    other.write_text(thresholds.read_text().replace('robot = "ur10e"', 'robot = "kuka_iiwa"'))
    for command in ("analyze", "monitor"):
        extra = ("--out", str(tmp_path / "o")) if command == "analyze" else ()
        p = _cli(command, "--robot", EX / "robot.toml", "--thresholds", other,
                 DATA / "collision_push_pose_1.csv", *extra)  # fmt: skip
        assert p.returncode == 2 and "robot = 'kuka_iiwa'" in p.stderr, p.stderr
    assert not (tmp_path / "o").exists()
