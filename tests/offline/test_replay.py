"""`sensorless monitor` replays a log through the live-robot CollisionMonitor: sample by
sample, it must find exactly the events `sensorless analyze` finds over the whole log, and
its residual must be the batch residual (two implementations of eq. 5 that share nothing
but the model)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sensorless.offline.analysis import find_events, summarize_log
from sensorless.offline.calibration import CalibrationSettings, calibrate
from sensorless.offline.logfile import read_log
from sensorless.offline.replay import monitor_for, replay
from sensorless.offline.robot import load_robot
from sensorless.offline.signals import signals
from sensorless.offline.thresholds_file import write_thresholds

EX = Path(__file__).resolve().parents[2] / "examples" / "ur10e"
DATA = EX / "data"
CALIBRATION = [
    "static_pose_p1.csv",
    "static_pose_p2.csv",
    "static_pose_p3.csv",
    "moving_20_02_05-20sec_12harm.csv",
    "moving_20_02_06-20sec_10harm.csv",
]
LOGS = ["collision_push_pose_1.csv", "moving_20_02_12-50sec_12harm.csv", "static_pose_p4.csv"]


@pytest.fixture(scope="module")
def calibrated():
    cfg = load_robot(EX / "robot.toml")
    model = cfg.build_model()
    runs = [signals(cfg, model, DATA / f) for f in CALIBRATION]
    th = calibrate(cfg, model, runs, CalibrationSettings())
    return cfg, model, th, runs


@pytest.mark.parametrize("name", LOGS)
def test_replay_events_equal_analyze(calibrated, name: str) -> None:
    cfg, model, th, _ = calibrated
    sig = signals(cfg, model, DATA / name)
    expected = find_events(sig, th.levels(sig.qd, sig.qdd, sig.load), th.collision_factor)
    lines = list(replay(cfg, th, DATA / name))
    events = [{k: v for k, v in e.items() if k != "type"} for e in lines if e["type"] == "event"]
    assert events == expected
    if name.startswith("collision"):
        assert len(events) == 4  # the four hand pushes of the data set
    latches = [e for e in lines if e["type"] == "collision"]
    assert len(latches) == sum(e["collision"] for e in expected)  # one latch per collision event
    # the first latch is analyze's collision_latched_at_s: one name, one meaning
    first = summarize_log(sig, th, expected)["collision_latched_at_s"]
    assert (latches[0]["t_s"] if latches else None) == first


def test_replay_residual_is_the_batch_residual(calibrated) -> None:
    cfg, model, th, _ = calibrated
    name = "collision_push_pose_1.csv"
    sig = signals(cfg, model, DATA / name)
    log = read_log(DATA / name, cfg.log)
    tau = cfg.spec.torque_from(log.effort)
    mon = monitor_for(cfg, th, float(np.median(np.diff(log.t))))
    r = np.array(
        [
            mon.step(log.t[k], log.q[k], log.qd[k], tau[k - 1] if k else tau[0]).r
            for k in range(len(log.t))
        ]
    )
    # the batch solves the same recursion in closed form, blockwise: equal to rounding
    np.testing.assert_allclose(r, sig.r, rtol=1e-9, atol=1e-9)


def test_monitor_cli_prints_json_lines_and_cost(calibrated, tmp_path: Path) -> None:
    cfg, _, th, runs = calibrated
    thr = tmp_path / "thr.toml"
    write_thresholds(th, cfg, thr, "test", runs)
    proc = subprocess.run(
        [sys.executable, "-m", "sensorless", "monitor", "--robot", str(EX / "robot.toml"),
         "--thresholds", str(thr), str(DATA / "collision_push_pose_1.csv")],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    lines = [json.loads(x) for x in proc.stdout.splitlines()]
    assert [x["type"] for x in lines].count("event") == 4
    cost = lines[-1]
    assert cost["type"] == "cost" and cost["samples"] == 1727
    assert 0 < cost["median_us"] <= cost["p99_us"] <= cost["max_us"]
