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
    low = scenario_from_dict(with_detection(upper_thresholds=[5.0] * 7), ROOT)
    assert isinstance(build_monitor(low, build_model(low)).levels, CollisionBehavior)
    high = scenario_from_dict(with_detection(upper_thresholds=[1e4] * 7), ROOT)
    hit, missed = run(low).log, run(high).log
    over_lower = np.any(np.abs(hit.r) > hit.level, axis=1)
    assert hit.collision.any() and over_lower.any()
    # (the impact is too fast here for samples between the levels: the residual jumps by
    # 39 % of the contact torque in one sample; tests/core/test_reactions.py holds a push)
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


def test_the_impact_itself_does_not_switch_to_the_acceleration_levels() -> None:
    """An impact decelerates the arm hard (81 rad/s² here, free motion at most 2.3): judged
    by the acceleration levels it would never latch. The phase is the one before it."""
    doc = with_detection(upper_thresholds=[1.0] * 7, acceleration_upper_thresholds=[1e3] * 7,
                         acceleration_thresholds=[0.5] * 7, acceleration_phase=5.0)  # fmt: skip
    log = run(scenario_from_dict(doc, ROOT)).log
    assert log.collision.any()


def test_errors_name_the_keys_the_user_wrote() -> None:
    with pytest.raises(ConfigError, match=r"^detection\.upper_thresholds must be > 0"):
        scenario_from_dict(with_detection(upper_thresholds=[0.0] * 7), ROOT)
    wrong = r"detection\.thresholds\[0\] = 0\.5 N·m exceeds detection\.acceleration_upper"
    with pytest.raises(ConfigError, match=wrong):
        scenario_from_dict(
            with_detection(upper_thresholds=[1.0] * 7, acceleration_upper_thresholds=[0.2] * 7),
            ROOT,
        )
