"""The core against the simulated 2R plant (closed loop, plant truth as the reference)."""

from __future__ import annotations

import numpy as np
import pytest

from sensorless.core.detection import isolate_link
from sensorless.core.observer import run_observer
from sensorless.core.planar2r import Planar2R

from helpers import DISC_ON_LINK1, DISC_ON_LINK2, STRETCHED, pd_gravity, simulate

THR = np.array([0.02, 0.02])


@pytest.mark.parametrize(("disc", "link"), [(DISC_ON_LINK1, 1), (DISC_ON_LINK2, 2)])
def test_isolation_in_simulation(model: Planar2R, disc, link: int) -> None:
    tr = simulate(model, (disc,), STRETCHED, pd_gravity(model, STRETCHED, kp=5.0), 2.0)
    r = run_observer(model, 50.0, tr.t, tr.q, tr.qd, tr.tau)
    settled = tr.t > 1.0
    assert np.all(tr.link[settled] == link)
    assert {isolate_link(rk, np.full(2, 1e-3)) for rk in r[settled]} == {link}
    if link == 1:
        assert np.abs(r[settled, 1]).max() < 1e-9  # eq. (9): distal residual untouched
