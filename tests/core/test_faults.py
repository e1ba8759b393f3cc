"""Sensor faults in the per-sample API: property tests over random finite and non-finite
samples. Whatever comes in, the monitor never reads a faulty sample as "no contact" (a
fault latches), never raises for a value (only for a wrong shape or type, documented), and
a faulty sample leaves the estimate as if it had never come."""

from __future__ import annotations

import contextlib
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sensorless.core.detection import ConstantLevels
from sensorless.core.faults import SensorFault, SensorLimits, sample_fault
from sensorless.core.monitor import CollisionMonitor
from sensorless.core.observer import MomentumObserver
from sensorless.core.planar2r import Planar2R
from sensorless.core.thresholds import StateLevels, StateThresholds

DT = 1e-3
MODEL = Planar2R()
LIMITS = SensorLimits.from_urdf_limits(
    (np.array([-3.0, -3.0]), np.array([3.0, 3.0])), np.array([4.0, 4.0]), np.array([60.0, 60.0])
)
TH = StateThresholds(a=(0.1, 0.1), b=(0.05, 0.05), c=(0.01, 0.01), coulomb=(0.2, 0.2))

# any float a sensor path can deliver: ordinary values, huge ones, nan and ±inf
ANY = st.one_of(
    st.floats(-3.0, 3.0),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, 1e6]),
)
SAMPLE = st.tuples(
    st.one_of(st.just(None), ANY),  # None: the next regular time stamp
    st.lists(ANY, min_size=2, max_size=2),
    st.lists(ANY, min_size=2, max_size=2),
    st.lists(ANY, min_size=2, max_size=2),
)


def _monitor(detector: str, limits: SensorLimits | None) -> CollisionMonitor:
    det = StateLevels(TH) if detector == "two-level" else ConstantLevels(0.05, 2, 2.0)
    return CollisionMonitor(MODEL, 50.0, det, DT, limits=limits)


def _expected_fault(t: float, t_prev: float | None, q, qd, tau, limits) -> bool:
    """Independent statement of the rule (module docstring of sensorless.core.faults)."""
    if not math.isfinite(t) or (t_prev is not None and not t - t_prev >= 1e-6):
        return True
    values = [*q, *qd, *tau]
    if not all(abs(v) <= 1e100 for v in values):  # nan compares False: a fault too
        return True
    if limits is None:
        return False
    return not (
        all(-3.1 <= v <= 3.1 for v in q)
        and all(abs(v) <= 6.0 for v in qd)
        and all(abs(v) <= 120.0 for v in tau)
    )


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    samples=st.lists(SAMPLE, min_size=1, max_size=25),
    detector=st.sampled_from(["constant", "two-level"]),
    with_limits=st.booleans(),
)
def test_monitor_never_reads_a_fault_as_no_contact(samples, detector, with_limits) -> None:
    limits = LIMITS if with_limits else None
    mon = _monitor(detector, limits)
    t_prev: float | None = None
    clock = 0.0
    faults = 0
    for t_in, q, qd, tau in samples:
        clock += DT
        t = clock if t_in is None else t_in
        rec = mon.step(t, np.array(q), np.array(qd), np.array(tau))
        if _expected_fault(t, t_prev, q, qd, tau, limits):
            assert rec.fault is not None
            assert rec.collision, "a faulty sample must never read as no collision"
            assert np.isnan(rec.r).all() and not rec.contact.any()
            faults += 1
        else:
            assert rec.fault is None
            t_prev = t
            assert np.isfinite(rec.r).all() and np.isfinite(rec.level).all()
            assert (rec.level > 0).all()
    assert len(mon.faults) == faults  # every one kept, none invented
    assert mon.collision or not faults  # a fault latches, and nothing here recovers it


@settings(max_examples=100, deadline=None)
@given(
    prefix=st.lists(st.lists(st.floats(-2.0, 2.0), min_size=2, max_size=2), max_size=10),
    bad=st.lists(ANY, min_size=2, max_size=2),
    suffix=st.lists(st.lists(st.floats(-2.0, 2.0), min_size=2, max_size=2), max_size=10),
)
def test_a_faulty_sample_leaves_the_monitor_as_if_it_never_came(prefix, bad, suffix) -> None:
    mon, twin = _monitor("two-level", None), _monitor("two-level", None)
    q0 = np.array([0.3, -0.4])
    g = MODEL.g(q0)
    k = 0
    for qd in prefix:
        for m in (mon, twin):
            m.step(k * DT, q0 + 1e-3 * np.array(qd), np.array(qd), g)
        k += 1
    faulty = not all(abs(v) <= 1e100 for v in bad)
    rec = mon.step(k * DT + 0.5 * DT, q0, np.array(bad), g)
    assert (rec.fault is not None) == faulty
    if not faulty:
        return
    for qd in suffix:
        k += 1
        a = mon.step(k * DT, q0 + 1e-3 * np.array(qd), np.array(qd), g)
        b = twin.step(k * DT, q0 + 1e-3 * np.array(qd), np.array(qd), g)
        np.testing.assert_array_equal(a.r, b.r)
        np.testing.assert_array_equal(a.level, b.level)
        assert a.collision  # the fault's latch holds until recovered


@settings(max_examples=100, deadline=None)
@given(qd=st.lists(ANY, min_size=2, max_size=2), t=ANY)
def test_two_level_detector_refuses_a_fault_and_keeps_its_state(qd, t) -> None:
    det, twin = StateLevels(TH), StateLevels(TH)
    for d in (det, twin):
        d.level(0.0, np.array([0.5, -0.5]))
    faulty = not (math.isfinite(t) and t >= 1e-6 and all(abs(v) <= 1e100 for v in qd))
    if faulty:
        with pytest.raises(SensorFault):
            det.level(t, np.array(qd))
    else:
        assert np.isfinite(det.level(t, np.array(qd))).all()
        return
    np.testing.assert_array_equal(
        det.level(DT, np.array([0.4, -0.4])), twin.level(DT, np.array([0.4, -0.4]))
    )


@settings(max_examples=100, deadline=None)
@given(q=st.lists(ANY, min_size=2, max_size=2), tau=st.lists(ANY, min_size=2, max_size=2))
def test_observer_update_raises_value_error_for_non_finite_and_keeps_state(q, tau) -> None:
    obs, twin = MomentumObserver(MODEL, 50.0), MomentumObserver(MODEL, 50.0)
    for o in (obs, twin):
        o.reset(0.0, np.array([0.3, -0.4]), np.zeros(2))
    if all(abs(v) <= 1e100 for v in (*q, *tau)):
        with np.errstate(all="ignore"):  # huge finite values may overflow M q̇: not our case
            obs.update(DT, np.array(q), np.zeros(2), np.array(tau))
        return
    if all(math.isfinite(v) for v in (*q, *tau)):  # beyond any sensor: the documented error
        with np.errstate(all="ignore"), contextlib.suppress(ValueError):
            obs.update(DT, np.array(q), np.zeros(2), np.array(tau))
        return
    with pytest.raises(ValueError, match="must be finite"):
        obs.update(DT, np.array(q), np.zeros(2), np.array(tau))
    np.testing.assert_array_equal(
        obs.update(DT, np.array([0.3, -0.4]), np.zeros(2), np.zeros(2)),
        twin.update(DT, np.array([0.3, -0.4]), np.zeros(2), np.zeros(2)),
    )


def test_sample_fault_names_signal_joint_value_and_bound() -> None:
    q, z = np.array([0.0, 0.0]), np.zeros(2)
    assert sample_fault(0.0, None, q, z, z, LIMITS) is None
    assert sample_fault(0.0, None, q, z, np.array([0.0, 130.0]), LIMITS) == (
        "tau[2] = 130 N·m exceeds ±120 (URDF limit, widened): no drive can do that"
    )
    assert sample_fault(0.0, 0.0, q, z, z, LIMITS) == (
        "t = 0.0 s does not follow the previous sample's 0.0 s"
    )
    with pytest.raises(ValueError, match="qd_max must be > 0"):
        SensorLimits(np.zeros(2), np.ones(2), np.zeros(2), np.ones(2))
