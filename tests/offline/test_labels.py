"""Scoring against labelled contacts: the counts worked out by hand."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from sensorless.config import ConfigError
from sensorless.offline.labels import Label, combine, read_labels, score


def _ev(start: float, collision: bool = True) -> dict:
    return {"start_s": start, "end_s": start + 0.2, "collision": collision}


def test_score_counts_detections_misses_false_alarms_and_delays() -> None:
    labels = [Label(2.0, 2.5), Label(6.0, 6.4), Label(10.0, 10.3)]
    # 2.1: detects label 1 (delay 0.1); 5.6: within 0.5 s before label 2 (delay −0.4);
    # 8.0: a false alarm; label 3 is missed; 6.2 is a second event of label 2 (no alarm)
    events = [_ev(2.1), _ev(5.6), _ev(6.2, collision=False), _ev(8.0)]
    s = score(events, labels, duration_s=60.0)
    assert (s["labels"], s["detected"], s["false_alarms"]) == (3, 2, 1)
    assert s["missed_label_starts_s"] == [10.0]
    # contact-free time: 60 s less the widened labels (1.5 + 1.4 + 1.3 s)
    assert s["contact_free_min"] == pytest.approx((60.0 - 4.2) / 60.0, abs=1e-4)
    assert s["false_alarms_per_min"] == pytest.approx(1 / ((60.0 - 4.2) / 60.0), abs=1e-3)
    assert s["delay_s"]["max"] == pytest.approx(0.1) and s["delay_s"]["p50"] == pytest.approx(-0.15)
    c = score(events, labels, 60.0, collisions_only=True)
    assert c["detected"] == 2 and c["false_alarms"] == 1  # the contact-only 6.2 is not counted
    total = combine([s, score([], [], 30.0)])
    assert total["detection_rate"] == pytest.approx(2 / 3, abs=1e-4)
    assert total["contact_free_min"] == pytest.approx(s["contact_free_min"] + 0.5, abs=1e-4)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("name,a,b\n", r"header file,start_s,end_s"),
        ("file,start_s,end_s\nlog.csv,1.0\n", r"row 2 has 2 fields"),
        ("file,start_s,end_s\nlog.csv,x,2\n", r"row 2: start_s, end_s must be numbers"),
        ("file,start_s,end_s\nlog.csv,3,2\n", r"row 2: need 0 <= start_s <= end_s"),
        ("file,start_s,end_s\ndir/log.csv,1,2\n", r"row 2: file must be a file name"),
        ("file,start_s,end_s\nlog.csv,1,3\nlog.csv,2,4\n", r"labels of log.csv overlap at 2.0 s"),
    ],
)
def test_bad_labels_name_the_row(tmp_path: Path, text: str, message: str) -> None:
    p = tmp_path / "labels.csv"
    p.write_text(text)
    with pytest.raises(ConfigError, match=message):
        read_labels(p)


def test_analyze_scores_a_log_against_its_labels(tmp_path: Path) -> None:
    from sensorless import cli

    ex = Path(__file__).resolve().parents[2] / "examples" / "ur10e"
    data, robot = ex / "data", ex / "robot.toml"
    th = tmp_path / "th.toml"
    cal = [data / f for f in ("static_pose_p1.csv", "moving_20_02_05-20sec_12harm.csv")]
    assert cli.main(["calibrate", "--robot", str(robot), *map(str, cal), "--out", str(th)]) == 0
    push = data / "collision_push_pose_1.csv"
    out = tmp_path / "a"
    assert cli.main(["analyze", "--robot", str(robot), "--thresholds", str(th), str(push),
                     "--out", str(out)]) == 0  # fmt: skip
    events = json.loads((out / "summary.json").read_text())["events"]
    # labels: the first event's start, and one at a time with no event (t = 0.5 s)
    labels = tmp_path / "labels.csv"
    first = events[0]["start_s"]
    labels.write_text(
        f"file,start_s,end_s\n{push.name},0.5,0.6\n{push.name},{first},{first + 0.1}\n"
    )
    out2 = tmp_path / "b"
    assert cli.main(["analyze", "--robot", str(robot), "--thresholds", str(th), str(push),
                     "--out", str(out2), "--labels", str(labels)]) == 0  # fmt: skip
    s = json.loads((out2 / "summary.json").read_text())["labels"]["contact"]
    assert s["labels"] == 2 and s["detected"] == 1 and s["missed_label_starts_s"] == [0.5]
    assert s["false_alarms"] == len([e for e in events if e["start_s"] > first + 0.6])


def test_calibrate_with_labels_gives_a_real_roc(tmp_path: Path) -> None:
    from sensorless import cli

    ex = Path(__file__).resolve().parents[2] / "examples" / "ur10e"
    data = ex / "data"
    labels = tmp_path / "labels.csv"
    labels.write_text("file,start_s,end_s\ncollision_push_pose_1.csv,2.0,3.0\n")
    code = cli.main(["calibrate", "--robot", str(ex / "robot.toml"),
                     str(data / "static_pose_p1.csv"),
                     str(data / "moving_20_02_05-20sec_12harm.csv"),
                     "--out", str(tmp_path / "th.toml"), "--report", str(tmp_path / "r"),
                     "--holdout", str(data / "static_pose_p2.csv"),
                     "--contact", str(data / "collision_push_pose_1.csv"),
                     "--labels", str(labels)])  # fmt: skip
    assert code == 0
    rows = json.loads((tmp_path / "r" / "summary.json").read_text())["roc"]
    rates = [r["detection_rate_state"] for r in rows]
    assert all(0.0 <= v <= 1.0 for v in rates)
    assert rates == sorted(rates, reverse=True)  # a higher margin detects no more
    fa = [r["false_alarms_per_min_state"] for r in rows]
    assert fa == sorted(fa, reverse=True)
