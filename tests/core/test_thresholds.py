"""State-dependent two-level thresholds: peak hold, envelope fit, per-sample = batch."""

from __future__ import annotations

import numpy as np
import pytest

from sensorless.core.thresholds import StateLevels, StateThresholds, fit_envelope, running_max


def test_running_max_is_the_windowed_max() -> None:
    x = np.random.default_rng(0).normal(size=(200, 2))
    for w in (1, 2, 7, 30):
        ref = np.array([x[max(0, k - w + 1) : k + 1].max(axis=0) for k in range(len(x))])
        np.testing.assert_array_equal(running_max(x, w), ref)


def test_envelope_recovers_a_known_bound_and_covers_every_sample() -> None:
    # |r| fills the band under 0.5 + 2 x1 + 3 x2 + 1 x3 (+ the stiction term): the tightest
    # envelope with a, b, c, d >= 0 is that plane, so the fit must find it
    rng = np.random.default_rng(2)
    N = 4000
    x1, x2, x3 = rng.uniform(0, 2, N), rng.uniform(0, 1, N), rng.uniform(0, 3, N)
    w = rng.uniform(0, 1, N)
    bound = 0.5 + 2 * x1 + 3 * x2 + 1.0 * x3
    r = (bound * rng.uniform(0, 1, N) ** 0.2 + 1.5 * w)[:, None]
    top = np.argsort(-bound)[:5]
    r[top, 0] = bound[top] + 1.5 * w[top]
    x4 = rng.uniform(0, 1, N)  # the own speed: not in this bound
    feats = np.stack([x1, x2, w, x3, x4], axis=-1)[:, None, :]
    a, b, c, d, _ = fit_envelope(r, feats, np.array([1.5]), beta=1.0)
    env = a + b * x1 + c * x2 + d * x3 + 1.5 * w
    assert np.all(env >= r[:, 0] - 1e-9)
    assert (a[0], b[0], c[0], d[0]) == pytest.approx((0.5, 2.0, 3.0, 1.0), abs=0.15)
    a0, b0, c0, d0, _ = fit_envelope(r, feats, np.array([1.5]), beta=1.0, load_term=False)
    assert d0[0] == 0.0 and np.all(a0 + b0 * x1 + c0 * x2 + 1.5 * w >= r[:, 0] - 1e-9)
    # without the load feature the same data need a larger mean threshold
    assert np.mean(a0 + b0 * x1 + c0 * x2) > np.mean(a + b * x1 + c * x2 + d * x3)
    # a bound that grows with the joint's own speed too: e is found with the others
    r4 = r + (1.2 * x4)[:, None]
    r4[top, 0] = bound[top] + 1.5 * w[top] + 1.2 * x4[top]
    a4, b4, c4, d4, e4 = fit_envelope(r4, feats, np.array([1.5]), beta=1.0, own_speed=True)
    assert np.all(a4 + b4 * x1 + c4 * x2 + d4 * x3 + e4 * x4 + 1.5 * w >= r4[:, 0] - 1e-9)
    assert e4[0] == pytest.approx(1.2, abs=0.2)


@pytest.mark.parametrize("load", [False, True])
def test_per_sample_detector_matches_batch_levels(load: bool) -> None:
    from sensorless.core.planar2r import Planar2R

    model = Planar2R()
    th = StateThresholds(
        a=(1.0, 0.5), b=(2.0, 0.1), c=(0.5, 0.2), coulomb=(3.0, 1.0), hold_samples=5,
        d=(0.05, 0.02) if load else (),
    )  # fmt: skip
    rng = np.random.default_rng(4)
    t = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, 100))  # non-uniform sample times
    qd = rng.normal(0, 0.2, (100, 2))
    q = np.cumsum(qd * 1e-3, axis=0) + np.array([0.4, -0.9])
    qdd = np.zeros_like(qd)  # backward difference over the actual steps, 0 first
    qdd[1:] = np.diff(qd, axis=0) / np.diff(t)[:, None]
    g = np.array([model.g(qk) for qk in q])
    levels = th.levels(qd, qdd, g)
    det = StateLevels(th, model)
    for k in range(100):
        np.testing.assert_allclose(det.level(t[k], qd[k], q[k]), levels[k], rtol=1e-12)
    det.reset()  # forgets the hold and the previous sample: the first level again
    np.testing.assert_allclose(det.level(t[0], qd[0], q[0]), levels[0], rtol=1e-12)
    if load:
        with pytest.raises(ValueError, match="need the model"):
            StateLevels(th)
        with pytest.raises(ValueError, match="need load"):
            th.levels(qd, qdd)


def test_thresholds_validate() -> None:
    with pytest.raises(ValueError, match="collision_factor must be > 1"):
        StateThresholds(a=(1.0,), b=(0.0,), c=(0.0,), coulomb=(1.0,), collision_factor=1.0)
    with pytest.raises(ValueError, match="b must have 2 entries"):
        StateThresholds(a=(1.0, 1.0), b=(0.0,), c=(0.0, 0.0), coulomb=(1.0, 1.0))


def test_a_constant_joint_has_no_state_terms_and_no_band() -> None:
    from sensorless.core.thresholds import StateThresholds

    one = (1.0, 2.0)
    th = StateThresholds(a=one, b=(0.5, 0.0), c=(0.1, 0.0), coulomb=(3.0, 4.0),
                         models=("state", "constant"), margins=(2.0, 1.5))  # fmt: skip
    ma, mb, _, band, _, _ = th.coefficients()
    np.testing.assert_array_equal(ma, [2.0, 3.0])
    np.testing.assert_array_equal(mb, [1.0, 0.0])
    np.testing.assert_array_equal(band, [th.beta * 3.0, 0.0])  # the constant has no band
    level = th.levels(np.array([[0.0, 0.0], [1.0, 1.0]]), np.zeros((2, 2)))
    np.testing.assert_allclose(level[:, 1], [3.0, 3.0])  # θ = m a, at rest and in motion
    with pytest.raises(ValueError, match=r"StateThresholds.b\[1\] = 0.5: joint 2's model is"):
        StateThresholds(
            a=one, b=(0.0, 0.5), c=(0.0, 0.0), coulomb=one, models=("state", "constant")
        )
    with pytest.raises(ValueError, match=r"models\[0\] = 'linear': expected one of"):
        StateThresholds(a=one, b=one, c=one, coulomb=one, models=("linear", "state"))
    with pytest.raises(ValueError, match=r"margins has 1 entries and a 2"):
        StateThresholds(a=one, b=one, c=one, coulomb=one, margins=(2.0,))


def test_a_short_coefficient_with_joint_models_is_a_clear_error() -> None:
    from sensorless.core.thresholds import StateThresholds

    with pytest.raises(ValueError, match=r"StateThresholds.b must have 2 entries like a"):
        StateThresholds(a=(1.0, 1.0), b=(0.0,), c=(0.0, 0.0), coulomb=(1.0, 1.0),
                        models=("state", "constant"))  # fmt: skip
