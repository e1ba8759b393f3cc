"""The batch residual over a log equals the per-sample observer."""

from __future__ import annotations

import numpy as np

from sensorless.core.batch import residual_batch
from sensorless.core.observer import run_observer
from sensorless.core.pinocchio_model import JointFriction, PinocchioModel
from sensorless.robots import PLANAR_2R_URDF


def _log(N: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.choice([0.01, 0.012, 0.0137], size=N))  # non-uniform, as real logs
    q = np.cumsum(rng.normal(0, 0.01, (N, 2)), axis=0)
    qd = rng.normal(0, 1, (N, 2))
    tau = rng.normal(0, 1, (N, 2))
    return t, q, qd, tau


def test_batch_residual_equals_run_observer_over_many_blocks(model) -> None:
    # analytic model (generic path) and Pinocchio model (its batch method), K·T ≫ block size
    t, q, qd, tau = _log(6000)
    for m in (
        model,
        PinocchioModel(PLANAR_2R_URDF, friction=JointFriction((0.1, 0.2), (0.3, 0.1), (0.0, 0.05))),
    ):
        ref = run_observer(m, [50.0, 80.0], t, q, qd, tau)
        got = residual_batch(m, [50.0, 80.0], t, q, qd, tau)
        np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-9)


def test_batch_residual_rejects_bad_logs_like_run_observer(model) -> None:
    import pytest

    t, q, qd, tau = _log(20)
    q[7, 1] = np.nan
    with pytest.raises(ValueError, match="q is not finite at row 7, column 1"):
        residual_batch(model, 50.0, t, q, qd, tau)
    t2 = t.copy()
    t2[5] = t2[4]
    with pytest.raises(ValueError, match=r"t must be strictly increasing: t\[5\]"):
        residual_batch(model, 50.0, t2, qd, qd, tau)
