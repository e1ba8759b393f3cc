"""libfranka's collision behaviour from a scenario's [detection]: contact above the lower
level, a latched collision (and the reaction) only above the upper one."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from sensorless.config import ConfigError
from sensorless.core.detection import CollisionBehavior
from sensorless.sim.runner import build_model, build_monitor, run
from sensorless.sim.scenario import scenario_from_dict

ROOT = Path(__file__).resolve().parents[2]
DOC = tomllib.loads((ROOT / "scenarios" / "panda" / "panda_link7.toml").read_text())


def with_detection(**keys) -> dict:
    return {**DOC, "detection": {**DOC["detection"], **keys}}


def test_upper_levels_latch_and_the_lower_ones_only_flag_contact() -> None:
    low = scenario_from_dict(with_detection(upper_thresholds=[1.0] * 7), ROOT)
    assert isinstance(build_monitor(low, build_model(low)).detector, CollisionBehavior)
    high = scenario_from_dict(with_detection(upper_thresholds=[1e4] * 7), ROOT)
    hit, missed = run(low).log, run(high).log
    over_lower = np.any(np.abs(hit.r) > hit.level, axis=1)
    assert hit.collision.any() and over_lower.any()
    first_latch = np.flatnonzero(hit.collision)[0]
    assert first_latch >= np.flatnonzero(over_lower)[0]  # contact first, then collision
    # with an upper level no push reaches: contact is flagged, nothing latches, no stop
    assert np.any(np.abs(missed.r) > missed.level) and not missed.collision.any()


def test_lower_above_upper_is_refused_by_key() -> None:
    with pytest.raises(ConfigError, match=r"detection\.thresholds\[0\] = 0\.5 N·m exceeds"
                                          r" detection\.upper_thresholds\[0\] = 0\.2"):  # fmt: skip
        scenario_from_dict(with_detection(upper_thresholds=[0.2] * 7), ROOT)
    with pytest.raises(ConfigError, match=r"two ways to give the collision level"):
        scenario_from_dict(with_detection(upper_thresholds=[1.0] * 7, collision_factor=2.0), ROOT)
    with pytest.raises(ConfigError, match=r"acceleration_thresholds need detection.upper"):
        scenario_from_dict(with_detection(acceleration_thresholds=[1.0] * 7), ROOT)
    with pytest.raises(ConfigError, match=r"upper_thresholds must have 7 entries"):
        scenario_from_dict(with_detection(upper_thresholds=[1.0] * 6), ROOT)
