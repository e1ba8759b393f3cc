"""The core against the simulated 2R plant (closed loop, plant truth as the reference)."""

from __future__ import annotations

import numpy as np
import pytest

from sensorless.core.identification import (
    identify_link2_tangential,
)
from sensorless.core.observer import run_observer
from sensorless.core.planar2r import Planar2R

from helpers import DISC_ON_LINK2, STRETCHED, pd_gravity, simulate

Q = np.array([1.2, -0.8])


def test_tangential_identification_in_simulated_steady_contact(model: Planar2R) -> None:
    # interior contact with a frictionless disc: the force is normal to link 2 (F_x = 0)
    tr = simulate(model, (DISC_ON_LINK2,), STRETCHED, pd_gravity(model, STRETCHED, kp=5.0), 2.0)
    r = run_observer(model, 50.0, tr.t, tr.q, tr.qd, tr.tau)
    k = -1
    got = identify_link2_tangential(model, tr.q[k], r[k])
    assert tr.link[k] == 2
    assert got.d2 == pytest.approx(tr.d[k], abs=1e-6)
    assert abs(got.Fy) == pytest.approx(tr.normal_force[k], rel=1e-5)
