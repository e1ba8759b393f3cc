"""The paper's Section V run, end to end, against the bands of the reproduction issue.

Bands come from the paper (Sect. V, Figs. 3–8) and the issue; the truth they are held to
is the plant's, never the observer's.
"""

from __future__ import annotations

import dataclasses
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from sensorless.report.summary import summarize
from sensorless.sim.runner import build_model, run
from sensorless.sim.scenario import Scenario, load_scenario

from conftest import PAPER_SCENARIO


@pytest.fixture(scope="module")
def summary(paper: Scenario) -> dict:
    return summarize(paper, run(paper), build_model(paper))


def test_detection_isolation(summary: dict) -> None:
    assert 0.6 <= summary["detection_s"] <= 1.0
    assert 0.0 <= summary["detection_delay_s"] <= 0.030
    assert summary["false_alarms"] == 0
    assert summary["true_link"] == 2 and summary["isolated_link"] == 2


def test_switch_and_contact_kept(summary: dict) -> None:
    assert 2.5 <= summary["switch_s"] <= 6.0
    assert summary["contact_lost"] is False


def test_hybrid_phase_performance(summary: dict) -> None:
    assert summary["hybrid_window_s"][0] == pytest.approx(summary["switch_s"] + 6.0)
    assert summary["f_mean"] == pytest.approx(0.1, rel=0.05)
    assert summary["s_rms_error"] <= 0.04
    # the paper's claim: normal-force peak-to-peak below 40 % of its mean
    assert summary["normal_force_peak_to_peak_rel"] <= 0.4
    assert summary["contact_angle_excursion_deg"] > 0.5  # it slides along the obstacle
    assert summary["max_abs_tau_nm"] < 1.0  # smooth transitions, no torque spike (Fig. 9)


def test_identification_against_plant_truth(summary: dict) -> None:
    assert summary["identified_contact_distance_m"] == pytest.approx(
        summary["true_contact_distance_m"], abs=0.01
    )
    assert summary["identified_normal_force_n"] == pytest.approx(
        summary["true_normal_force_n"], rel=0.10
    )


def _seed_summary(seed: int) -> dict:
    sc = load_scenario(PAPER_SCENARIO)
    return summarize(sc, run(sc, seed=seed), build_model(sc))


def test_twenty_encoder_offset_seeds() -> None:
    with ProcessPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(_seed_summary, range(1, 21)))
    assert [r["false_alarms"] for r in results] == [0] * 20
    assert all(r["switch_s"] is not None for r in results)
    assert all(r["isolated_link"] == 2 for r in results)
    assert all(r["contact_lost"] is False for r in results)


def test_same_seed_same_trajectory_bit_for_bit(paper: Scenario) -> None:
    short = dataclasses.replace(
        paper, simulation=dataclasses.replace(paper.simulation, duration=1.5)
    )
    a, b = run(short, seed=5).log, run(short, seed=5).log
    for name, col in a.columns().items():
        np.testing.assert_array_equal(col, b.columns()[name], err_msg=name)
    c = run(short, seed=6).log
    assert not np.array_equal(a.q_meas, c.q_meas)
