"""Supervisor switching, including the encoder-dither trap of the literal velocity test."""

from __future__ import annotations

import numpy as np
import pytest

from sensorless.core.supervisor import Phase, Supervisor, SupervisorConfig

HIT = (True, True)  # (collision latched, contact now)
CLEAR = (False, False)
RES = np.array([np.pi / 4096, np.pi / 2048])  # the paper's encoders
TS = 1e-3


def _feed(sup: Supervisor, q: np.ndarray, qd: np.ndarray, det=HIT) -> list[Phase]:
    return [sup.update(k * TS, q[k], qd[k], *det) for k in range(len(q))]


def _sup(**kwargs) -> Supervisor:
    return Supervisor(SupervisorConfig(**kwargs), 2, TS)


def _dither(n: int) -> tuple[np.ndarray, np.ndarray]:
    # at rest in contact, a quantized loop toggles between neighbouring counts on both joints
    rng = np.random.default_rng(0)
    counts = rng.integers(0, 2, (n, 2))
    q = np.array([1.7, -1.1]) + counts * RES
    qd = np.vstack([np.zeros(2), np.diff(q, axis=0) / TS])  # raw differentiation
    return q, qd


def test_literal_velocity_test_never_switches_under_dither() -> None:
    q, qd = _dither(3000)
    assert np.abs(qd).max() > 0.5  # 0.77 rad/s per count in 1 ms
    sup = _sup(test="velocity")
    assert Phase.HYBRID not in _feed(sup, q, qd)


def test_displacement_test_switches_under_dither_after_dwell() -> None:
    q, qd = _dither(3000)
    sup = _sup()
    assert sup.window == 176  # samples spanning Δt = 0.175 s at 1 kHz
    phases = _feed(sup, q, qd)
    first = phases.index(Phase.HYBRID)
    # COLLISION from sample 0; the window fills with samples 1..176: switch at 0.176 s
    assert first * TS == pytest.approx(0.176, abs=0.5 * TS)


@pytest.mark.parametrize(("speed", "switches"), [(0.010, True), (0.020, False)])
def test_displacement_test_is_the_paper_speed_bound_for_steady_motion(speed, switches) -> None:
    n = 1000
    direction = np.array([0.6, 0.8])
    q = np.outer(np.arange(n) * TS * speed, direction)
    qd = np.tile(speed * direction, (n, 1))
    assert (Phase.HYBRID in _feed(_sup(), q, qd)) is switches


def test_quasi_static_without_contact_clears_the_episode() -> None:
    sup = _sup()
    sup.update(0.0, np.zeros(2), np.zeros(2), *HIT)
    assert sup.phase is Phase.COLLISION
    cleared = []
    for k in range(1, 300):
        sup.update(k * TS, np.zeros(2), np.zeros(2), True, False)  # latched, no contact now
        cleared.append(sup.cleared)
    # cleared once, when the window spans Δt; the owner then recovers its latch
    assert cleared.index(True) == 175 and cleared.count(True) == 1
    assert sup.phase is Phase.COLLISION  # the latch was not recovered here: it re-enters


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"v_thres": 0.0}, "v_thres"), ({"dwell": -1.0}, "dwell"), ({"test": "bogus"}, "test")],
)
def test_bad_config(kwargs, match) -> None:
    with pytest.raises(ValueError, match=match):
        SupervisorConfig(**kwargs)
