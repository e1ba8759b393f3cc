"""State-dependent two-level thresholds: peak hold, envelope fit, per-sample = batch."""

from __future__ import annotations

import numpy as np
import pytest

from sensorless.core.thresholds import StateThresholds, TwoLevelDetector, fit_envelope, running_max


def test_running_max_is_the_windowed_max() -> None:
    x = np.random.default_rng(0).normal(size=(200, 2))
    for w in (1, 2, 7, 30):
        ref = np.array([x[max(0, k - w + 1) : k + 1].max(axis=0) for k in range(len(x))])
        np.testing.assert_array_equal(running_max(x, w), ref)


def test_envelope_recovers_a_known_bound_and_covers_every_sample() -> None:
    # |r| fills the band under 0.5 + 2 x1 + 3 x2 (+ the stiction term): the tightest
    # envelope with a, b, c >= 0 is that line, so the fit must find it
    rng = np.random.default_rng(2)
    N = 4000
    x1, x2 = rng.uniform(0, 2, N), rng.uniform(0, 1, N)
    w = rng.uniform(0, 1, N)
    bound = 0.5 + 2 * x1 + 3 * x2
    r = (bound * rng.uniform(0, 1, N) ** 0.2 + 1.5 * w)[:, None]
    r[np.argsort(-(bound))[:5], 0] = (
        bound[np.argsort(-(bound))[:5]] + 1.5 * w[np.argsort(-(bound))[:5]]
    )
    feats = np.stack([x1, x2, w], axis=-1)[:, None, :]
    a, b, c = fit_envelope(r, feats, np.array([1.5]), beta=1.0)
    env = a + b * x1 + c * x2 + 1.5 * w
    assert np.all(env >= r[:, 0] - 1e-9)
    assert (a[0], b[0], c[0]) == pytest.approx((0.5, 2.0, 3.0), abs=0.15)


def test_per_sample_detector_matches_batch_levels() -> None:
    th = StateThresholds(
        a=(1.0, 0.5), b=(2.0, 0.1), c=(0.5, 0.2), coulomb=(3.0, 1.0), hold_samples=5
    )
    rng = np.random.default_rng(4)
    t = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, 100))  # non-uniform sample times
    qd = rng.normal(0, 0.2, (100, 2))
    qdd = np.zeros_like(qd)  # backward difference over the actual steps, 0 first
    qdd[1:] = np.diff(qd, axis=0) / np.diff(t)[:, None]
    levels = th.levels(qd, qdd)
    det = TwoLevelDetector(th)
    for k in range(100):
        np.testing.assert_allclose(det.level(t[k], qd[k]), levels[k], rtol=1e-12)
    det.reset()  # forgets the hold and the previous sample: the first level again
    np.testing.assert_allclose(det.level(t[0], qd[0]), levels[0], rtol=1e-12)


def test_thresholds_validate() -> None:
    with pytest.raises(ValueError, match="collision_factor must be > 1"):
        StateThresholds(a=(1.0,), b=(0.0,), c=(0.0,), coulomb=(1.0,), collision_factor=1.0)
    with pytest.raises(ValueError, match="b must have 2 entries"):
        StateThresholds(a=(1.0, 1.0), b=(0.0,), c=(0.0, 0.0), coulomb=(1.0, 1.0))
