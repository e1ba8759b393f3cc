"""Thresholds, arming delay and isolation (eq. 8), algebraically and in simulation."""

from __future__ import annotations

import numpy as np
import pytest

from sensorless.core.detection import ConstantLevels, isolate_link

THR = np.array([0.02, 0.02])


@pytest.mark.parametrize(
    ("r", "link"),
    [([0.0, 0.0], 0), ([0.05, 0.0], 1), ([0.05, -0.03], 2), ([0.0, 0.03], 2), ([0.019, 0.0], 0)],
)
def test_isolate_last_joint_over_threshold(r: list[float], link: int) -> None:
    assert isolate_link(np.array(r), THR) == link


def test_constant_levels_are_read_only() -> None:
    det = ConstantLevels(THR, 2, collision_factor=2.0)
    level = det.level(0.0, np.zeros(2))
    np.testing.assert_array_equal(level, THR)
    assert det.collision_factor == 2.0
    with pytest.raises(ValueError, match="read-only"):
        level[0] = 1.0


def test_bad_thresholds() -> None:
    with pytest.raises(ValueError, match="thresholds must be > 0"):
        ConstantLevels([0.02, -1.0], 2)
    with pytest.raises(ValueError, match=r"thresholds must have shape \(2,\)"):
        ConstantLevels([0.02, 0.1, 0.1], 2)
    with pytest.raises(ValueError, match="collision_factor must be finite and >= 1"):
        ConstantLevels(0.02, 2, collision_factor=0.5)
