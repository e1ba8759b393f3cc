"""The reactions study (sensorless.report.reactions), run once: what its table must show.

Numbers measured on this project's MuJoCo Panda (link 7, `sensorless scenario new` hits at
0.25, 0.5 and 1.0 m/s). The bands are the issue's: the transient impact peak does not depend
on the reaction (it is over before detection), reflex and admittance reactions cut the
clamping force by at least 80 % against no reaction and against a category-2 stop and keep
it under the ISO/TS 15066 hand value (140 N), and every run stays finite.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from sensorless.report.reactions import STRATEGIES

# its module fixtures are expensive runs: one worker runs the whole module (make test: xdist)
pytestmark = pytest.mark.xdist_group("reactions_study")

ROOT = Path(__file__).resolve().parents[2]


def _study_module():
    spec = importlib.util.spec_from_file_location(
        "reactions_study", ROOT / "studies" / "reactions.py"
    )
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def rows(tmp_path_factory: pytest.TempPathFactory) -> list[dict]:
    out = tmp_path_factory.mktemp("reactions")
    rows = _study_module().study(out, workers=2)
    assert (out / "table.md").read_text().count("\n") == len(rows) + 2
    assert (out / "contact_force.png").stat().st_size > 10_000
    return rows


def pick(rows, reaction: str, case: str, speed: float) -> dict:
    (row,) = [
        r for r in rows if (r["reaction"], r["case"], r["speed_m_s"]) == (reaction, case, speed)
    ]
    return row


def test_the_table_covers_every_strategy_case_and_speed(rows) -> None:
    assert len(rows) == len(STRATEGIES) * 2 * 3
    assert all(r["finite"] for r in rows)
    assert all(r["peak_contact_force_n"] for r in rows)  # every run touched
    assert all(r["true_link"] == 7 for r in rows)  # link 7 is hit first, as the files say
    # no run blew up: joint speeds stay within 6x the URDF limits (the stiff hand's rebound
    # at 1 m/s reaches 4.9x; a diverged run is orders beyond, and `finite` holds it)
    assert max(r["velocity_limit_ratio"] for r in rows) < 6.0


@pytest.mark.parametrize("speed", [0.25, 0.5, 1.0])
def test_the_transient_impact_peak_is_the_same_for_every_reaction(rows, speed) -> None:
    peaks = [pick(rows, name, "transient", speed)["first_peak_n"] for name in STRATEGIES]
    assert max(peaks) - min(peaks) <= 0.01 * max(peaks)  # measured: no spread at all
    # and it grows with the speed, as an impact does
    assert pick(rows, "none", "transient", speed)["first_peak_n"] > 20.0 * speed


@pytest.mark.parametrize("speed", [0.25, 0.5, 1.0])
def test_reflex_and_admittance_cut_the_clamping_force(rows, speed) -> None:
    none = pick(rows, "none", "clamping", speed)["clamp_force_n"]
    stop2 = pick(rows, "stop2", "clamping", speed)["clamp_force_n"]
    assert none > 40.0 and stop2 > 2.0  # a clamp to cut: the arm keeps pressing
    for name in ("torque_reflex", "admittance"):
        clamp = pick(rows, name, "clamping", speed)["clamp_force_n"]
        assert clamp <= 0.2 * none and clamp <= 0.2 * stop2, name
        assert clamp < 140.0  # ISO/TS 15066, hand, quasi-static


def test_stops_hold_the_clamp_while_the_reflexes_back_off(rows) -> None:
    for speed in (0.25, 0.5, 1.0):
        assert pick(rows, "stop2", "clamping", speed)["contact_duration_s"] > 1.4
        assert pick(rows, "reversal", "clamping", speed)["retraction_m"] > 0.04
        assert pick(rows, "admittance", "clamping", speed)["retraction_m"] > 0.001


def test_the_papers_hybrid_keeps_the_slow_contact_and_regulates_f(rows) -> None:
    row = pick(rows, "hybrid", "transient", 0.25)
    assert row["switch_s"] is not None and row["contact_duration_s"] > 1.4
    assert row["f_error_rel"] is not None and row["f_error_rel"] < 0.1
    assert np.isfinite(row["f_mean"])


def test_every_strategy_stays_finite_and_within_effort_limits_over_100_random_hits() -> None:
    """About 50 s alone: 100 MuJoCo Panda runs (20 bases × 5 hits, two processes), every
    reaction drawn."""
    from collections import Counter

    from sensorless.report.reactions import randomized_hits

    hits = randomized_hits(n_bases=20, per_base=5, workers=2)  # link, speed, obstacle drawn
    assert len(hits) == 100 and not [h for h in hits if "error" in h]
    assert Counter(h["reaction"] for h in hits).keys() == set(STRATEGIES)
    assert all(h["finite"] and h["latched"] for h in hits)
    worst = max(hits, key=lambda h: h["command_over_limit_nm"])
    assert worst["command_over_limit_nm"] <= 1e-9, worst  # every reaction's own command
    assert max(h["applied_over_limit_nm"] for h in hits) <= 1e-9


def test_the_damped_reflexes_come_to_rest_without_a_second_impact(rows) -> None:
    for name in ("floating", "torque_reflex"):
        for case in ("transient", "clamping"):
            for speed in (0.25, 0.5, 1.0):
                row = pick(rows, name, case, speed)
                assert row["time_to_stop_s"] is not None and row["time_to_stop_s"] < 1.5
                assert row["clamp_force_n"] == 0.0  # nothing touches from 0.5 s to 1 s


def test_the_committed_scenarios_are_what_generate_writes() -> None:
    from sensorless.report.reactions import SCENARIOS, scenario_texts

    texts = scenario_texts()
    assert sorted(texts) == sorted(p.name for p in SCENARIOS.glob("*.toml"))
    for name, text in texts.items():
        assert (SCENARIOS / name).read_text(encoding="utf-8") == text, name
