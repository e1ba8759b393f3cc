"""The study report: every table against numbers worked out by hand from a few rows; the ROC
from stored residual peaks against runs made at the other threshold; the HTML page is whole,
self-contained, and renders in headless Chromium."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from sensorless.report.sensitivity import first_crossing, staircase
from sensorless.report.study_page import write_report
from sensorless.report.study_tables import AnalysisConfig, analyze, direction_label, roc, status
from sensorless.study import execute, load_study

ROOT = Path(__file__).resolve().parents[2]


def row(run: int, **kw) -> dict:
    """A result row: a detected link-5 hit by default (threshold 1 N·m)."""
    base = {
        "run": run, "error": None, "param.payload": 0.0, "detection_threshold_nm": [1.0, 1.0],
        "contact_onset_s": 1.0, "detection_s": 1.002, "detection_delay_s": 0.002,
        "true_link": 5, "false_alarms": 0, "isolated_link": 5, "isolated_link_location": None,
        "isolated_link_combined": None, "residual_free_peak_ratio": 0.5,
        "residual_contact_peak_ratio": 1.0,
        "crossing_ratio": [0.2, 1.0], "crossing_delay_s": [0.0, 0.002],
        "roc_exact_below_scale": None, "force_at_detection_n": 10.0,
        "peak_contact_force_n": 20.0, "contact_direction": [0.0, -1.0, 0.0],
        "approach_speed_mps": 0.3, "wall_s": 0.5,
    }  # fmt: skip
    base.update(kw)
    return base


def test_status_and_per_link_detection_by_hand() -> None:
    w = 0.05
    rows = [
        row(0),
        row(1, detection_s=1.004, detection_delay_s=0.004),
        row(2, detection_s=1.010, detection_delay_s=0.010),
        row(3, detection_s=1.2, detection_delay_s=0.2),  # late
        row(4, detection_s=None, detection_delay_s=None),  # missed
        row(5, detection_s=0.5, detection_delay_s=-0.5, false_alarms=1),  # before contact
        row(6, contact_onset_s=None, detection_s=None),  # never touched: not a contact run
        row(7, error="RuntimeError: diverged"),
    ]
    assert [status(r, w) for r in rows[:6]] == [
        "detected", "detected", "detected", "late", "missed", "alarmed before contact"
    ]  # fmt: skip
    rep = analyze(rows, AnalysisConfig(delay_window=w), ["payload"], [], "t")
    (link,) = rep.tables["detection_by_link"]
    assert link["runs"] == 6 and link["detected_pct"] == pytest.approx(50.0)
    assert (link["late"], link["missed"], link["alarmed_before_contact"]) == (1, 1, 1)
    assert link["delay_p50_ms"] == pytest.approx((4 + 10) / 2)  # of 2, 4, 10, 200 ms
    assert link["delay_max_ms"] == pytest.approx(200.0)
    assert rep.failed == 1 and rep.runs == 8
    # speed bins: every contact run sits at 0.3 m/s
    (speed,) = rep.tables["detection_by_speed"]
    assert speed["speed_mps"] == "0.2–0.4" and speed["runs"] == 6


def test_false_alarms_isolation_and_sensitivity_by_hand() -> None:
    rows = [
        row(0, **{"param.payload": 0.0}),
        row(1, **{"param.payload": 0.1}, false_alarms=1, residual_free_peak_ratio=1.2),
        row(2, **{"param.payload": 0.1}, isolated_link=3, isolated_link_location=5,
            isolated_link_combined=5, force_at_detection_n=4.0),
        row(3, **{"param.payload": 0.2}, false_alarms=2, residual_free_peak_ratio=2.0,
            contact_direction=[0.0, 0.2, 0.9]),
        row(4, **{"param.payload": 0.2}, detection_s=None, detection_delay_s=None,
            peak_contact_force_n=3.0),
    ]  # fmt: skip
    rep = analyze(rows, AnalysisConfig(), ["payload"], [], "t")
    fa = {(r["key"], r["values"]): r for r in rep.tables["false_alarms"]}
    assert fa[("all runs", "")]["false_alarm_pct"] == pytest.approx(40.0)
    assert fa[("payload", "0")]["false_alarm_pct"] == 0.0  # 3 values: one bin each
    assert fa[("payload", "0.1")]["false_alarm_pct"] == pytest.approx(50.0)
    assert fa[("payload", "0.2")]["false_alarm_pct"] == pytest.approx(50.0)
    (iso,) = rep.tables["isolation"]  # detected runs 0-3 (run 4 missed)
    assert iso["runs"] == 4 and iso["eq8_correct_pct"] == pytest.approx(75.0)
    assert iso["location_runs"] == 1 and iso["location_correct_pct"] == 100.0
    sens = {r["direction"]: r for r in rep.tables["sensitivity"]}
    assert direction_label([0.0, 0.2, 0.9]) == "+z" and direction_label([0.1, -0.5, 0.2]) == "-y"
    assert sens["-y"]["smallest_detected_n"] == 4.0  # runs 0, 1, 2 detected at 10, 10, 4 N
    assert sens["-y"]["largest_undetected_n"] == 3.0  # run 4, never detected, 3 N peak
    assert sens["+z"]["detected"] == 1 and sens["+z"]["largest_undetected_n"] is None


def test_staircase_and_first_crossing() -> None:
    t = np.arange(8) * 1e-3
    m = np.array([0.0, 0.5, 0.4, 0.5004, 1.2, 1.1, 3.0, 2.0])
    ratio, delay = staircase(t, m, step=1e-3)
    assert ratio == [0.0, 0.5, 1.2, 3.0]  # 0.5004 is within 0.1 % of 0.5: not kept
    assert delay == pytest.approx([0.0, 1e-3, 4e-3, 6e-3])
    assert first_crossing(ratio, delay, 0.3) == pytest.approx(1e-3)
    assert first_crossing(ratio, delay, 1.2) == pytest.approx(6e-3)  # strictly above
    assert first_crossing(ratio, delay, 3.0) is None


def test_roc_from_stored_peaks_by_hand() -> None:
    """Runs A, B at θ = 1 N·m and C at 2 N·m; the reference θ is their median, 1 N·m."""
    a = row(
        0, residual_free_peak_ratio=0.5, crossing_ratio=[0.3, 1.2], crossing_delay_s=[0.0, 0.01]
    )
    b = row(1, residual_free_peak_ratio=0.8, crossing_ratio=[0.1, 1.5], crossing_delay_s=[0.0, 0.1])
    c = row(2, detection_threshold_nm=[2.0, 2.0], residual_free_peak_ratio=0.6,
            crossing_ratio=[0.25, 0.75], crossing_delay_s=[0.0, 0.03],
            roc_exact_below_scale=0.6)  # fmt: skip
    curve = roc([a, b, c], window=0.05)
    L = np.asarray(curve["threshold_nm"])
    i1 = int(np.argmin(np.abs(L - 1.0)))
    assert L[i1] == pytest.approx(1.0, rel=1e-12)
    # at 1 N·m: free peaks 0.5, 0.8 and 1.2 N·m (C's 0.6 × 2): C alarms before its contact
    assert curve["false_alarm_rate"][i1] == pytest.approx(1 / 3)
    # A crosses 1 N·m (its 1.2) at 10 ms, B (1.5) at 100 ms > 50 ms, C not counted
    assert curve["detection_rate"][i1] == pytest.approx(1 / 3)
    assert curve["median_delay_ms"][i1] == pytest.approx(55.0)
    # C's crossing of 1 N·m is scale 0.5 of its own 2 N·m: before its reaction at 0.6
    assert curve["exact"][i1] == 1.0
    i2 = int(np.argmin(np.abs(L - 1.4125375)))  # 10^(3/20): C's scale 0.71 is after it
    assert curve["exact"][i2] == pytest.approx(2 / 3)
    # no alarm at 1.41 N·m; A (1.2) never crosses it, B at 100 ms, C (0.75 > 0.71) at 30 ms
    assert curve["false_alarm_rate"][i2] == 0.0
    assert curve["detection_rate"][i2] == pytest.approx(1 / 3)
    assert curve["median_delay_ms"][i2] == pytest.approx(65.0)
    rep = analyze([a, b, c], AnalysisConfig(false_alarm_target=0.0, mark_threshold=1.0),
                  ["payload"], [], "t")  # fmt: skip
    (k,) = rep.tables["roc_knee"]
    assert k["knee_threshold_nm"] == pytest.approx(10 ** (2 / 20))  # first above C's 1.2 N·m
    assert k["at_mark_false_alarm_rate"] == pytest.approx(1 / 3)


def _report(tmp_path: Path) -> Path:
    rows = [row(i, true_link=4 + i % 3, contact_direction=[[1, 0, 0], [0, 0, -1]][i % 2],
                **{"param.payload": 0.05 * i}) for i in range(12)]  # fmt: skip
    rows[3].update(false_alarms=1, residual_free_peak_ratio=1.3)
    rep = analyze(rows, AnalysisConfig(), ["payload"], [], "synthetic")
    return write_report(rep, tmp_path)


def test_report_files_are_whole_and_self_contained(tmp_path) -> None:
    page = _report(tmp_path)
    for stem in ("roc", "detection_by_link", "sensitivity", "false_alarms"):
        for ext in ("png", "svg"):
            assert (tmp_path / "figures" / f"{stem}.{ext}").stat().st_size > 1000
    assert not list(tmp_path.rglob("*.partial*"))
    text = page.read_text(encoding="utf-8")
    srcs = re.findall(r'src="([^"]*)"', text)
    assert len(srcs) == 4 and all(s.startswith("data:image/png;base64,") for s in srcs)
    assert "http" not in text and "<link" not in text  # nothing fetched from anywhere
    assert text.count("<table>") == 7


def _chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def test_report_renders_in_headless_chromium(tmp_path) -> None:
    browser = _chromium()
    if browser is None:
        if os.environ.get("SENSORLESS_REQUIRE_BROWSER"):
            pytest.fail("chromium is not installed (make test installs Debian's package)")
        pytest.skip("chromium is not installed (make test installs Debian's package)")
    page = _report(tmp_path / "study")
    shot = tmp_path / "shot.png"
    subprocess.run(
        [browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
         "--no-first-run", "--disable-background-networking", "--disable-component-update",
         "--disable-sync", f"--user-data-dir={tmp_path / 'profile'}", "--hide-scrollbars",
         "--window-size=1200,5000", f"--screenshot={shot}", page.as_uri()],
        check=True, capture_output=True, timeout=120,
    )  # fmt: skip
    from matplotlib.image import imread

    img = imread(shot)[..., :3]
    assert img.shape[:2] == (5000, 1200)
    # the figures were decoded and drawn: matplotlib's first colour (#1f77b4, the bars and
    # curves) covers thousands of pixels; text and table borders never use it
    blue = np.all(np.abs(img - np.array([0x1F, 0x77, 0xB4]) / 255) < 0.03, axis=2)
    assert blue.sum() > 5000


def test_roc_from_peaks_is_the_run_at_the_other_threshold(tmp_path) -> None:
    """The paper's 2R at θ_a = 0.02 N·m and θ_b = 0.01 N·m, the same encoder seeds: what the
    θ_b run's stored residual says of θ_a is what the θ_a run did (false alarm or not, and
    the delay), because nothing reacts before the hybrid switch (after 1.1 s); and the ROC of
    the θ_b runs alone passes through the θ_a runs' point."""
    th_a, th_b = 0.02, 0.01
    study = tmp_path / "s.toml"
    study.write_text(
        f'[study]\nname = "two"\nbase = "{ROOT / "scenarios" / "paper_2r.toml"}"\n'
        "[grid]\n"
        '"simulation.duration" = [1.1]\n'
        f'"detection.thresholds" = [[{th_a!r}, {th_a!r}], [{th_b!r}, {th_b!r}]]\n'
        '"sensors.seed" = [3, 7]\n',
        encoding="utf-8",
    )
    st = load_study(study)
    execute(st, tmp_path / "out", workers=2, progress=False)
    import pyarrow.parquet as pq

    rows = pq.read_table(tmp_path / "out" / "results.parquet").to_pylist()
    assert all(r["error"] is None and r["roc_exact_below_scale"] is None for r in rows)
    for seed in (3, 7):
        mine = [r for r in rows if r["param.sensors.seed"] == seed]
        a, b = (next(r for r in mine if r["param.detection.thresholds"][0] == th)
                for th in (th_a, th_b))  # fmt: skip
        assert a["false_alarms"] == 0  # the paper's threshold: no false alarm (the knee)
        assert b["residual_free_peak_ratio"] * th_b <= th_a
        assert a["detection_delay_s"] == pytest.approx(
            first_crossing(b["crossing_ratio"], b["crossing_delay_s"], th_a / th_b), abs=1e-12
        )
    low = [r for r in rows if r["param.detection.thresholds"][0] == th_b]
    high = [r for r in rows if r["param.detection.thresholds"][0] == th_a]
    curve = roc(low, window=0.1, levels=[th_a])
    assert curve["false_alarm_rate"] == [0.0]
    assert curve["detection_rate"] == [1.0]
    delays = [1e3 * r["detection_delay_s"] for r in high]
    assert curve["median_delay_ms"][0] == pytest.approx(float(np.median(delays)), abs=1e-9)
