"""Scenario validation: every bad key or value is named."""

from __future__ import annotations

import copy
import dataclasses
import tomllib

import pytest

from sensorless.sim.scenario import ConfigError, load_scenario, scenario_from_dict

from conftest import PAPER_SCENARIO

BASE = tomllib.loads(PAPER_SCENARIO.read_text())


def _with(path: str, value) -> dict:
    data = copy.deepcopy(BASE)
    *parents, key = path.split(".")
    node = data
    for p in parents:
        node = node[p]
    if value is _DELETE:
        del node[key]
    else:
        node[key] = value
    return data


_DELETE = object()


def test_paper_scenario_loads_with_paper_values() -> None:
    sc = load_scenario(PAPER_SCENARIO)
    assert sc.observer.K == (50.0, 50.0)
    assert sc.detection.thresholds == (0.02, 0.02)
    assert sc.sensors.resolution == pytest.approx((3.14159265 / 4096, 3.14159265 / 2048))
    assert sc.plant.kind == "rk4" and sc.plant.step == 0.0005 and sc.n == 2
    assert sc.obstacles[0].center == (0.4, 0.0) and sc.obstacles[0].stiffness == 50.0


@pytest.mark.parametrize(
    ("path", "value", "match"),
    [
        ("observer.gain", 3.0, "unknown key observer.gain"),
        ("bogus", 1, "unknown key bogus"),
        ("observer.K", [50.0, -1.0], "observer.K must be > 0"),
        ("observer.K", [50.0], "observer.K must have 2 entries"),
        ("observer.K", "fifty", "observer.K must be an array"),
        ("hybrid.K_Pf", 0.0, "hybrid.K_Pf must be > 0"),
        ("hybrid.f_d", True, "hybrid.f_d must be a number"),
        ("plant.step", 0.0003, "whole number of plant.step"),
        ("plant.step", 0.002, "whole number of plant.step"),
        ("plant.kind", "ode45", "plant.kind must be one of"),
        ("robot.model", "puma", "robot.model must be one of"),
        ("robot.gravity", [0.0, 0.0, -9.81], "robot.gravity is for URDF robots"),
        ("motion.q_goal", [1.0], "motion.q_goal must have 2 entries"),
        ("free_motion.on_collision", "stop", r"'stop' is now 'stop2' \(with a \[hybrid\] table"),
        ("free_motion.on_collision", "continue", r"on_collision = 'continue' is now 'none'"),
        ("free_motion.on_collision", "hybrid", r"'hybrid' is now 'stop2' with hybrid\.after"),
        ("free_motion.on_collision", "stop2", r"hybrid\.after = 'none' but free_motion\.on_coll"),
        ("hybrid.after", _DELETE, "missing key hybrid.after"),
        ("hybrid.after", "stop1", r"hybrid\.after must be one of 'none', 'stop2'"),
        ("detection.collision_factor", 0.5, "collision_factor must be >= 1"),
        ("simulation.duration", _DELETE, "missing key simulation.duration"),
        ("supervisor.test", "psychic", r"supervisor\.test must be one of"),
        ("sensors.seed", 1.5, "sensors.seed must be an integer"),
        ("robot.planar2r.m2", -0.1, r"robot\.planar2r\.m2 must be > 0"),
        ("detection.arming_delay", float("nan"), "detection.arming_delay must be finite"),
    ],
)
def test_bad_values_are_named(path: str, value, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        scenario_from_dict(_with(path, value), PAPER_SCENARIO.parent)


def test_bad_obstacle_and_missing_table() -> None:
    data = copy.deepcopy(BASE)
    data["obstacles"][0]["type"] = "cone"
    with pytest.raises(ConfigError, match=r"obstacles\[0\]\.type must be 'circle'"):
        scenario_from_dict(data, PAPER_SCENARIO.parent)
    data["obstacles"][0].update(type="sphere", center=[0.4, 0.0, 0.0])
    with pytest.raises(ConfigError, match=r"the rk4 plant takes type = 'circle'"):
        scenario_from_dict(data, PAPER_SCENARIO.parent)
    data = copy.deepcopy(BASE)
    data["obstacles"][0]["radius"] = 0.0
    with pytest.raises(ConfigError, match=r"obstacles\[0\].*radius must be > 0"):
        scenario_from_dict(data, PAPER_SCENARIO.parent)
    data = copy.deepcopy(BASE)
    del data["hybrid"]
    with pytest.raises(ConfigError, match=r"\[hybrid\] and \[supervisor\] go together"):
        scenario_from_dict(data, PAPER_SCENARIO.parent)
    data = copy.deepcopy(BASE)
    del data["motion"]
    with pytest.raises(ConfigError, match=r"missing table \[motion\]"):
        scenario_from_dict(data, PAPER_SCENARIO.parent)


def test_replace_revalidates() -> None:
    sc = load_scenario(PAPER_SCENARIO)
    with pytest.raises(ConfigError, match=r"observer\.K must have 2 entries"):
        dataclasses.replace(sc, observer=dataclasses.replace(sc.observer, K=(1.0, 2.0, 3.0)))
    with pytest.raises(ConfigError, match="the paper's parameters"):
        heavy = dataclasses.replace(sc.robot.planar2r, m2=1.0)
        dataclasses.replace(
            sc,
            plant=dataclasses.replace(sc.plant, kind="mujoco"),
            robot=dataclasses.replace(sc.robot, planar2r=heavy),
        )


def test_unreadable_and_malformed_files(tmp_path) -> None:
    with pytest.raises(ConfigError, match=r"cannot read .*nope\.toml: No such file"):
        load_scenario(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = 'x'\n[observer\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_scenario(bad)


def test_joint_count_is_derived_not_given(tmp_path) -> None:
    from pathlib import Path

    sc = load_scenario(PAPER_SCENARIO)
    assert sc.n == 2
    with pytest.raises(ValueError, match="init=False"):
        dataclasses.replace(sc, n=3)  # not a field one can set
    panda = load_scenario(PAPER_SCENARIO.parent / "panda" / "panda_link7.toml")
    assert panda.n == 7
    with pytest.raises(ConfigError, match="URDF not found"):
        robot = dataclasses.replace(panda.robot, path=Path(tmp_path / "nowhere.urdf"))
        dataclasses.replace(panda, robot=robot)
