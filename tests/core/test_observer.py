"""Momentum observer (eq. 5): closed-form step response, steady contact, determinism, errors."""

from __future__ import annotations

import numpy as np
import pytest

from sensorless.core.observer import MomentumObserver, run_observer
from sensorless.core.planar2r import Planar2R


@pytest.mark.parametrize("K", [5.0, 50.0, 2000.0])
def test_step_response_is_one_minus_exp_with_unit_dc_gain(model: Planar2R, K: float) -> None:
    # Arm held at rest by τ = g(q) − τ_c: p ≡ 0, α = g, so eq. (6) is driven by a step τ_c.
    q = np.array([0.4, -0.9])
    tau_c = np.array([0.07, -0.03])
    rng = np.random.default_rng(0)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.5e-3, 1.5e-3, 3000))])  # non-uniform
    Q = np.tile(q, (t.size, 1))
    tau = np.tile(model.g(q) - tau_c, (t.size, 1))
    r = run_observer(model, K, t, Q, np.zeros_like(Q), tau)
    expected = np.outer(1.0 - np.exp(-K * t), tau_c)
    np.testing.assert_allclose(r, expected, rtol=0, atol=1e-14)
    # unit DC gain: what is left at the end is the exp(−K t) tail, nothing else
    np.testing.assert_allclose(r[-1], tau_c, atol=np.exp(-K * t[-1]) * 0.07 + 1e-14)


def test_online_and_batch_are_bit_identical(model: Planar2R) -> None:
    rng = np.random.default_rng(3)
    N = 500
    t = np.arange(N) * 1e-3
    q = np.cumsum(rng.normal(0, 1e-3, (N, 2)), axis=0)
    qd = rng.normal(0, 0.5, (N, 2))
    tau = rng.normal(0, 0.1, (N, 2))
    batch = run_observer(model, [50.0, 30.0], t, q, qd, tau)
    obs = MomentumObserver(model, [50.0, 30.0])
    obs.reset(t[0], q[0], qd[0])
    online = np.array(
        [np.zeros(2)] + [obs.update(t[k], q[k], qd[k], tau[k - 1]) for k in range(1, N)]
    )
    np.testing.assert_array_equal(batch, online)


def test_bad_input_is_named(model: Planar2R) -> None:
    with pytest.raises(ValueError, match=r"K must be > 0"):
        MomentumObserver(model, [50.0, 0.0])
    with pytest.raises(ValueError, match=r"K must have shape \(2,\)"):
        MomentumObserver(model, [50.0, 1.0, 2.0])
    obs = MomentumObserver(model, 50.0)
    with pytest.raises(RuntimeError, match="before reset"):
        obs.update(0.0, np.zeros(2), np.zeros(2), np.zeros(2))
    obs.reset(0.0, np.zeros(2), np.zeros(2))
    with pytest.raises(ValueError, match=r"qd must be finite"):
        obs.update(1e-3, np.zeros(2), np.array([np.nan, 0.0]), np.zeros(2))
    with pytest.raises(ValueError, match=r"q must have shape \(2,\), got \(3,\)"):
        obs.update(1e-3, np.zeros(3), np.zeros(2), np.zeros(2))
    with pytest.raises(ValueError, match="sample time must increase"):
        obs.update(0.0, np.zeros(2), np.zeros(2), np.zeros(2))
    t = np.array([0.0, 1e-3, 1e-3])
    z = np.zeros((3, 2))
    with pytest.raises(ValueError, match=r"strictly increasing: t\[2\]"):
        run_observer(model, 50.0, t, z, z, z)
    bad = z.copy()
    bad[1, 1] = np.inf
    with pytest.raises(ValueError, match="tau is not finite at row 1, column 1"):
        run_observer(model, 50.0, np.arange(3.0), z, z, bad)
    with pytest.raises(ValueError, match=r"q must have shape \(3, 2\)"):
        run_observer(model, 50.0, np.arange(3.0), np.zeros((3, 1)), z, z)
