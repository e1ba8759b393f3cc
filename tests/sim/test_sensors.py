"""Encoder quantization and differentiated velocity."""

from __future__ import annotations

import numpy as np
import pytest

from sensorless.sim.sensors import DifferentiatedVelocity, Encoder

RES = np.array([np.pi / 4096, np.pi / 2048])


def test_encoder_error_within_half_count_and_on_grid() -> None:
    enc = Encoder.with_random_offset(RES, np.random.default_rng(7))
    q = np.random.default_rng(8).uniform(-3, 3, (5000, 2))
    meas = np.array([enc.measure(x) for x in q])
    assert np.all(np.abs(meas - q) <= RES / 2 + 1e-15)
    counts = (meas - enc.offset) / RES
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)
    # uniform error: its spread is Δ/√12 (independent of the code)
    np.testing.assert_allclose((meas - q).std(axis=0), RES / np.sqrt(12), rtol=0.05)


def test_offsets_are_seeded() -> None:
    a = Encoder.with_random_offset(RES, np.random.default_rng(1)).offset
    b = Encoder.with_random_offset(RES, np.random.default_rng(1)).offset
    c = Encoder.with_random_offset(RES, np.random.default_rng(2)).offset
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_velocity_difference_and_filter_step() -> None:
    v = DifferentiatedVelocity(1e-3, tau_filter=0.02)
    v.reset(np.zeros(1), np.zeros(1))
    raw = [v.update(np.array([k * 1e-3])) for k in range(1, 101)]  # 1 rad/s ramp
    np.testing.assert_allclose(raw, 1.0, rtol=1e-9)
    # filtered: exact first-order step response sampled, 1 − e^{−t/τ}
    assert v.filtered[0] == pytest.approx(1 - np.exp(-0.1 / 0.02), rel=1e-9)


def test_bad_sensor_input() -> None:
    with pytest.raises(ValueError, match="offset must lie in"):
        Encoder(RES, RES)
    with pytest.raises(ValueError, match="resolution must be > 0"):
        Encoder(np.array([0.0, 1.0]), np.zeros(2))
    with pytest.raises(ValueError, match="tau must be >= 0"):
        DifferentiatedVelocity(1e-3, -1.0)
