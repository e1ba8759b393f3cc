"""Sensor faults in recorded logs: refused in calibration, reported (never read as contacts)
in analysis. The UR10e logs as recorded have none; glitches are injected into copies."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from sensorless.config import InputError
from sensorless.core.faults import SensorLimits, log_faults
from sensorless.offline.analysis import find_events, summarize_log
from sensorless.offline.calibration import CalibrationSettings, calibrate
from sensorless.offline.replay import replay
from sensorless.offline.robot import load_robot
from sensorless.offline.signals import signals

EX = Path(__file__).resolve().parents[2] / "examples" / "ur10e"
DATA = EX / "data"
CFG = load_robot(EX / "robot.toml")
MODEL = CFG.build_model()


def _glitched(tmp_path: Path, name: str, rows: int | range, column: int, value: str) -> Path:
    """A copy of log ``name`` with the 1-based ``rows`` (one or a range), ``column``
    replaced by ``value``."""
    lines = (DATA / name).read_text().splitlines()
    for row in [rows] if isinstance(rows, int) else rows:
        cells = lines[row - 1].split(",")
        cells[column - 1] = value
        lines[row - 1] = ",".join(cells)
    out = tmp_path / name
    out.write_text("\n".join(lines) + "\n")
    return out


@pytest.mark.parametrize("name", sorted(p.name for p in DATA.glob("*.csv")))
def test_the_recorded_logs_have_no_faults(name: str) -> None:
    assert signals(CFG, MODEL, DATA / name).faults == ()


def test_a_current_glitch_is_refused_in_calibration_with_row_and_column(tmp_path: Path) -> None:
    # 1e6 A in one current cell (joint 2, column 15) of a static log: it would set joint 2's
    # constant term to ~1e6 N·m if absorbed
    bad = _glitched(tmp_path, "static_pose_p1.csv", 400, 15, "1000000")
    run = signals(CFG, MODEL, bad)
    assert [row for row, _ in run.faults] == [400]
    assert re.search(r"tau\[2\] = \S+ N·m exceeds ±660", run.faults[0][1])
    with pytest.raises(InputError, match=r"static_pose_p1.csv: 1 sensor fault\(s\), row 400"):
        calibrate(CFG, MODEL, [run], CalibrationSettings())


def test_a_huge_sample_in_an_analyzed_log_is_a_fault_not_an_event(tmp_path: Path) -> None:
    clean = signals(CFG, MODEL, DATA / "collision_push_pose_1.csv")
    bad = signals(CFG, MODEL, _glitched(tmp_path, "collision_push_pose_1.csv", 300, 16, "1e300"))
    assert [row for row, _ in bad.faults] == [300]
    assert np.isnan(bad.r[299]).all() and np.isfinite(np.delete(bad.r, 299, axis=0)).all()
    # thresholds from all contact-free logs; the faulty sample changes no event
    runs = [signals(CFG, MODEL, p) for p in sorted(DATA.glob("[sm]*.csv"))]
    th = calibrate(CFG, MODEL, runs, CalibrationSettings())
    ev_clean = find_events(clean, th.levels(clean.qd, clean.qdd, clean.load), th.collision_factor)
    ev_bad = find_events(bad, th.levels(bad.qd, bad.qdd, bad.load), th.collision_factor)
    assert len(ev_clean) >= 2  # the pushes of the log
    assert [(e["start_s"], e["link"]) for e in ev_bad] == [
        (e["start_s"], e["link"]) for e in ev_clean
    ]
    summary = summarize_log(bad, th, ev_bad)
    assert summary["sensor_fault_count"] == 1 and summary["sensor_faults"][0]["row"] == 300
    assert [w["code"] for w in summary["warnings"]] == ["sensor_fault"]
    lines = list(replay(CFG, th, bad.log.path))
    assert [ln["row"] for ln in lines if ln["type"] == "sensor_fault"] == [300]
    assert len([ln for ln in lines if ln["type"] == "event"]) == len(ev_clean)


def test_an_isolated_encoder_jump_is_a_fault_a_fast_motion_is_not() -> None:
    t = np.arange(6) * 0.002
    lim = SensorLimits.from_urdf_limits(
        (np.full(1, -6.0), np.full(1, 6.0)), np.full(1, 2.0), np.full(1, 100.0)
    )
    z = np.zeros((6, 1))
    q = np.zeros((6, 1))
    q[3] = 0.5  # there and back in 2 ms: 250 rad/s
    assert [k for k, _ in log_faults(t, q, z, z, lim)] == [3]
    ramp = (2.9 * t)[:, None]  # fast but within the widened 3 rad/s: no fault
    assert log_faults(t, ramp, z + 2.9, z, lim) == []
    step = np.where(t >= 0.006, 0.5, 0.0)[:, None]  # a jump that stays: not isolated
    assert log_faults(t, step, z, z, lim) == []


def test_a_block_of_faults_is_reported_as_a_blind_span(tmp_path: Path) -> None:
    # 100 rows of 1e6 A on joint 2, about 1 s: a sensor out
    path = _glitched(tmp_path, "collision_push_pose_1.csv", range(301, 401), 15, "1000000")
    run = signals(CFG, MODEL, path)
    th = calibrate(CFG, MODEL, [signals(CFG, MODEL, DATA / "static_pose_p1.csv")],
                   CalibrationSettings())  # fmt: skip
    events = find_events(run, run.levels(th), th.collision_factor)
    codes = {w["code"]: w["message"] for w in summarize_log(run, th, events)["warnings"]}
    assert "sensor_fault" in codes
    assert re.match(r"rows 301–400 are all faults: for 1\.\d+ s", codes["sensor_fault_span"])


def test_after_a_block_of_faults_analyze_has_the_live_monitors_levels(tmp_path: Path) -> None:
    from sensorless.offline.replay import monitor_for

    # five rows of 1e6 A on joint 2
    path = _glitched(tmp_path, "collision_push_pose_1.csv", range(301, 306), 15, "1000000")
    run = signals(CFG, MODEL, path)
    th = calibrate(CFG, MODEL, [signals(CFG, MODEL, DATA / "static_pose_p1.csv"),
                                signals(CFG, MODEL, DATA / "moving_20_02_05-20sec_12harm.csv")],
                   CalibrationSettings())  # fmt: skip
    offline = run.levels(th)
    mon = monitor_for(CFG, th, float(np.median(np.diff(run.t))))
    ok = np.flatnonzero(run.ok)
    tau_prev = run.tau[ok[0]]
    for k in ok:  # the valid rows, as replay feeds them
        rec = mon.step(float(run.t[k]), run.log.q[k], run.log.qd[k], tau_prev)
        tau_prev = run.tau[k]
        np.testing.assert_allclose(rec.level, offline[k], rtol=1e-9, atol=1e-12)
        if k > 0:
            np.testing.assert_allclose(rec.r, run.r[k], rtol=1e-9, atol=1e-9)


def test_a_thresholds_file_round_trips_exactly_and_names_its_friction(tmp_path: Path) -> None:
    from sensorless.offline.thresholds_file import load_thresholds, write_thresholds

    runs = [signals(CFG, MODEL, DATA / "static_pose_p1.csv")]
    th = calibrate(CFG, MODEL, runs, CalibrationSettings())
    path = tmp_path / "th.toml"
    write_thresholds(th, CFG, path, "test", runs)
    assert load_thresholds(path, CFG) == th  # every float to the last bit
    text = path.read_text()
    path.write_text(text.replace("friction_model = [21.", "friction_model = [22.", 1))
    with pytest.raises(InputError, match="the friction model changed since the calibration"):
        load_thresholds(path, CFG)
