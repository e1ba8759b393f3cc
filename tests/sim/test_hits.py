"""[hit]: an obstacle placed on the planned path by kinematics alone, checked in MuJoCo."""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path

import numpy as np
import pytest

from sensorless.config import ConfigError
from sensorless.report.summary import summarize
from sensorless.sim.runner import build_model, run
from sensorless.sim.scenario import scenario_from_dict

ROOT = Path(__file__).resolve().parents[2]
BASE = ROOT / "studies" / "panda" / "base.toml"


def _doc(**hit) -> dict:
    doc = tomllib.loads(BASE.read_text(encoding="utf-8"))
    doc["hit"].update(hit)
    return doc


@pytest.mark.parametrize(("link", "point", "speed"), [(7, 0.0, 0.5), (5, 0.5, 0.3), (3, 0.3, 0.2)])
def test_the_link_asked_is_hit_at_the_speed_asked(link, point, speed) -> None:
    sc = scenario_from_dict(_doc(link=link, point=point, speed=speed), BASE.parent)
    hit = sc.hit
    t_hit = sc.motion.t_start + hit.time * sc.motion.move_time
    assert sc.simulation.duration == pytest.approx(t_hit + hit.after, abs=1e-3)
    s = summarize(sc, run(sc), build_model(sc))
    assert s["true_link"] == link  # MuJoCo's contact: the truth
    # the 1 mm gap and tracking error: contact within 15 ms of the planned time
    assert abs(s["contact_onset_s"] - t_hit) < 0.015
    # the measured approach speed (the touching point's, into the contact normal)
    assert s["approach_speed_mps"] == pytest.approx(speed, rel=0.15)
    assert s["false_alarms"] == 0


def test_point_orders_the_points_by_normal_speed() -> None:
    """Without a speed rescale, point = 0 is the fastest point: the hit is fastest."""
    speeds = []
    for point in (0.0, 0.6):
        sc = scenario_from_dict(_doc(link=6, point=point, speed=0.0), BASE.parent)
        assert sc.motion.move_time == 2.0
        speeds.append(summarize(sc, run(sc), build_model(sc))["approach_speed_mps"])
    assert speeds[0] > speeds[1] > 0.05


def test_the_obstacle_is_clear_of_the_arm_until_the_hit() -> None:
    """Placements for link 4 over times, points and speeds: no contact before the planned
    hit (within the 1 mm gap and the tracking error), and link 4 touches first."""
    placed = set()
    cases = [(0.3, 0.0, 0.4), (0.35, 0.3, 0.3), (0.4, 0.6, 0.5), (0.45, 0.9, 0.25),
             (0.5, 0.45, 0.35), (0.55, 0.15, 0.45)]  # fmt: skip
    for time, point, speed in cases:
        sc = scenario_from_dict(_doc(link=4, time=time, point=point, speed=speed), BASE.parent)
        placed.add(sc.obstacles[0].center)
        t_hit = sc.motion.t_start + time * sc.motion.move_time
        short = dataclasses.replace(
            sc, simulation=dataclasses.replace(sc.simulation, duration=round(t_hit + 0.02, 3))
        )
        L = run(short).log
        touching = np.flatnonzero(L.contact_link)
        assert touching.size, (time, point)
        assert L.t[touching[0]] > t_hit - 0.015, (time, point)
        assert L.contact_link[touching[0]] == 4, (time, point)
    assert len(placed) == 6


@pytest.mark.parametrize(
    ("hit", "match"),
    [
        ({"time": 1.0}, r"hit.time must be in \(0, 1\)"),
        ({"point": 1.0}, r"hit.point must be in \[0, 1\)"),
        ({"link": 0}, r"hit.link must be a joint number >= 1"),
        ({"link": 8}, r"hit.link must be in 1..7"),
        ({"speed": -1.0}, r"hit.speed must be >= 0"),
        ({"obstacle": 2}, r"hit.obstacle must be in 0..0"),
        ({"speed": 1e-3}, r"hit.speed = 0.001 m/s needs a move time"),
        ({"bogus": 1}, r"unknown key hit.bogus"),
    ],
)
def test_bad_hit_keys_are_named(hit, match) -> None:
    with pytest.raises(ConfigError, match=match):
        scenario_from_dict(_doc(**hit), BASE.parent)


def test_hit_needs_a_urdf_arm_and_a_move() -> None:
    doc = _doc()
    doc["motion"]["move_time"] = 0.0
    with pytest.raises(ConfigError, match=r"needs motion.move_time > 0"):
        scenario_from_dict(doc, BASE.parent)
    paper = tomllib.loads((ROOT / "scenarios" / "paper_2r.toml").read_text(encoding="utf-8"))
    paper["hit"] = {"link": 2}
    with pytest.raises(ConfigError, match=r"\[hit\] places obstacles for URDF robots"):
        scenario_from_dict(paper, ROOT / "scenarios")
