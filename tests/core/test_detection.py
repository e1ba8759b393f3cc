"""Thresholds, arming delay and isolation (eq. 8), algebraically and in simulation."""

from __future__ import annotations

import numpy as np
import pytest

from sensorless.core.detection import ThresholdDetector, isolate_link
from sensorless.core.observer import run_observer
from sensorless.core.planar2r import Planar2R

from helpers import DISC_ON_LINK1, DISC_ON_LINK2, STRETCHED, pd_gravity, simulate

THR = np.array([0.02, 0.02])


@pytest.mark.parametrize(
    ("r", "link"),
    [([0.0, 0.0], 0), ([0.05, 0.0], 1), ([0.05, -0.03], 2), ([0.0, 0.03], 2), ([0.019, 0.0], 0)],
)
def test_isolate_last_joint_over_threshold(r: list[float], link: int) -> None:
    assert isolate_link(np.array(r), THR) == link


def test_detector_arming_delay_and_link() -> None:
    det = ThresholdDetector(THR, 2, arming_delay=0.1)
    det.reset(0.0)
    early = det.update(0.05, np.array([0.5, 0.5]))
    assert not early.collided and early.exceeded.all() and early.link == 0
    late = det.update(0.1, np.array([-0.5, 0.0]))
    assert late.collided and late.link == 1


@pytest.mark.parametrize(("disc", "link"), [(DISC_ON_LINK1, 1), (DISC_ON_LINK2, 2)])
def test_isolation_in_simulation(model: Planar2R, disc, link: int) -> None:
    tr = simulate(model, (disc,), STRETCHED, pd_gravity(model, STRETCHED, kp=5.0), 2.0)
    r = run_observer(model, 50.0, tr.t, tr.q, tr.qd, tr.tau)
    settled = tr.t > 1.0
    assert np.all(tr.link[settled] == link)
    assert {isolate_link(rk, np.full(2, 1e-3)) for rk in r[settled]} == {link}
    if link == 1:
        assert np.abs(r[settled, 1]).max() < 1e-9  # eq. (9): distal residual untouched


def test_bad_thresholds() -> None:
    with pytest.raises(ValueError, match="thresholds must be > 0"):
        ThresholdDetector([0.02, -1.0], 2)
    with pytest.raises(ValueError, match=r"thresholds must have shape \(2,\)"):
        ThresholdDetector([0.02, 0.1, 0.1], 2)
    with pytest.raises(ValueError, match="arming_delay"):
        ThresholdDetector(0.02, 2, arming_delay=float("nan"))
    det = ThresholdDetector(0.02, 2)
    with pytest.raises(RuntimeError, match="before reset"):
        det.update(0.0, np.zeros(2))
