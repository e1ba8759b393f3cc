"""CollisionMonitor and its parts (sliding maximum, latch, levels, isolation, events), core only.

The residual is driven in closed form: a Planar2R held at rest at ``q*`` with
``tau_applied = g(q*) − τ_ext`` has ``p = 0`` and ``α = g(q*)`` at every sample, so the
observer's mean contact torque over each sample is exactly ``τ_ext`` and the residual obeys
eq. (7) sampled with a zero-order hold: ``r_k = e^{−K T} r_{k−1} + (1 − e^{−K T}) τ_ext,k``,
i.e. ``r = τ_ext (1 − e^{−K t})`` for a constant ``τ_ext`` applied from ``t = 0``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from types import SimpleNamespace

import numpy as np
import pytest

from sensorless.core import filters
from sensorless.core.control import ComputedTorqueController, HybridGains, HybridTask
from sensorless.core.detection import ConstantLevels
from sensorless.core.events import EventTracker
from sensorless.core.faults import SensorLimits
from sensorless.core.filters import SlidingMax
from sensorless.core.monitor import CollisionMonitor, CollisionRecord, MonitorRecord, TaskController
from sensorless.core.planar2r import Planar2R
from sensorless.core.supervisor import Phase
from sensorless.core.thresholds import StateLevels, StateThresholds, running_max
from sensorless.core.trajectory import StraightPath
from sensorless.offline.analysis import find_events

DT = 1e-3  # s, sample period of every closed-form drive below
K = 50.0  # 1/s, observer gain (the paper's)
Q_STAR = np.array([0.4, -0.9])  # rad, an arbitrary configuration with g(q*) != 0
ZERO = np.zeros(2)


def monitor_2r(
    thresholds: float = 0.1,
    collision_factor: float = 1.0,
    arming_delay: float = 0.0,
    gains: float | np.ndarray = K,
) -> CollisionMonitor:
    model = Planar2R()
    det = ConstantLevels(thresholds, 2, collision_factor)
    return CollisionMonitor(model, gains, det, DT, arming_delay=arming_delay)


def drive_at_rest(
    mon: CollisionMonitor, tau_ext: Callable[[int], np.ndarray], k_range: range
) -> list[MonitorRecord]:
    """Samples ``k`` of ``k_range`` at ``t_k = k DT``, at rest at ``Q_STAR``; ``tau_ext(k)`` is
    the external torque over ``[t_{k−1}, t_k]`` (so the applied torque is ``g − τ_ext``)."""
    g = mon.model.g(Q_STAR)
    return [mon.step(k * DT, Q_STAR, ZERO, g - tau_ext(k)) for k in k_range]


def const(*tau: float, start: int = 1, stop: int | None = None) -> Callable[[int], np.ndarray]:
    """``τ_ext`` over the sample intervals ``start <= k < stop`` (None: forever), else 0."""
    v = np.array(tau, dtype=float)
    return lambda k: v if k >= start and (stop is None or k < stop) else ZERO


# --------------------------------------------------------------------------- SlidingMax
@pytest.mark.parametrize("window", [1, 2, 7, 30])
@pytest.mark.parametrize("shape", [(), (3,), (2, 3)])
def test_sliding_max_equals_running_max(window: int, shape: tuple[int, ...]) -> None:
    rng = np.random.default_rng(window)
    x = rng.normal(size=(203, *shape))  # 203: not a multiple of any window
    sm = SlidingMax(window, shape)
    online = []
    for xk in x:
        out = sm.update(xk)
        online.append(np.array(out))
        if isinstance(out, np.ndarray):  # (shape () gives a numpy scalar)
            out[...] = 1e9  # a fresh array: scribbling on it must not reach the next sample
    np.testing.assert_array_equal(np.array(online), running_max(x, window))
    # and, as a cross-check of running_max itself, the brute-force window maximum
    brute = np.array([x[max(0, k - window + 1) : k + 1].max(axis=0) for k in range(len(x))])
    np.testing.assert_array_equal(np.array(online), brute)


def test_sliding_max_reset_forgets_every_sample() -> None:
    rng = np.random.default_rng(1)
    sm = SlidingMax(7, (2,))
    for xk in rng.normal(size=(20, 2)) + 100.0:  # large values that must not survive
        sm.update(xk)
    sm.reset()
    y = rng.normal(size=(30, 2))
    np.testing.assert_array_equal(np.array([sm.update(v) for v in y]), running_max(y, 7))


class _CountingMaximum:
    def __init__(self) -> None:
        self.elements = 0

    def __call__(self, a, b, out=None):
        self.elements += np.size(a)
        return np.maximum(a, b, out=out)

    def accumulate(self, a, axis=0, out=None):
        self.elements += np.size(a)
        return np.maximum.accumulate(a, axis=axis, out=out)

    def reduce(self, a, *args, **kwargs):
        self.elements += np.size(a)
        return np.maximum.reduce(a, *args, **kwargs)


class _CountingNumpy:
    """numpy, except that the maximum functions count the elements they read."""

    def __init__(self) -> None:
        self.maximum = _CountingMaximum()

    def max(self, a, *args, **kwargs):
        self.maximum.elements += np.size(a)
        return np.max(a, *args, **kwargs)

    amax = max

    def __getattr__(self, name: str):
        return getattr(np, name)


@pytest.mark.parametrize("window", [1, 8, 64, 512])
def test_sliding_max_work_per_sample_does_not_grow_with_the_window(monkeypatch, window) -> None:
    # Structure, not time: per sample one row for the prefix maximum, one for the answer, and
    # one block pass of `window` rows every `window` samples — at most 3 rows a sample
    # amortized, whatever the window. A rebuild of the window per sample would read `window`.
    counting = _CountingNumpy()
    monkeypatch.setattr(filters, "np", counting)
    sm = SlidingMax(window, (3,))
    x = np.random.default_rng(3).normal(size=(2048, 3))
    out = [sm.update(xk) for xk in x]
    rows_per_sample = counting.maximum.elements / (3 * len(x))
    assert rows_per_sample <= 3.0
    monkeypatch.undo()
    np.testing.assert_array_equal(np.array(out), running_max(x, window))


# ------------------------------------------------------------------ closed-form residual
def test_residual_at_rest_is_the_eq7_step_response() -> None:
    # different gains per joint, a torque on each joint of either sign
    gains = np.array([50.0, 20.0])
    tau = np.array([0.15, -0.07])
    mon = monitor_2r(thresholds=10.0, gains=gains)  # levels far away: only r matters here
    recs = drive_at_rest(mon, const(*tau), range(501))
    t = np.arange(501) * DT
    expected = tau * (1.0 - np.exp(-np.outer(t, gains)))
    np.testing.assert_allclose(np.array([r.r for r in recs]), expected, rtol=0, atol=1e-9)
    assert np.array_equal(recs[0].r, ZERO)  # first sample starts the observer at r = 0


# ------------------------------------------------------------------------------ latch
def test_contact_clears_by_itself_collision_latches_until_recover() -> None:
    # θ = 0.1 N·m (one level), τ_ext = 0.5 N·m on joint 1 over samples 1..50, then 0.
    # Contact from the first k with 0.5 (1 − e^{−K k T}) > 0.1: k T > ln(1/0.8)/K = 4.46 ms,
    # so k = 5 (k = 4 gives 0.0906, k = 5 gives 0.1106).
    # At k = 50, r1 = 0.5 (1 − e^{−2.5}) = 0.45896; it then decays as r1 e^{−K (t − 0.05)}
    # and falls to 0.1 after ln(4.5896)/K = 30.48 ms: contact clears at k = 50 + 31 = 81.
    mon = monitor_2r(thresholds=0.1)
    recs = drive_at_rest(mon, const(0.5, 0.0, stop=51), range(301))
    contact = np.array([r.contact[0] for r in recs])
    latched = np.array([r.collision for r in recs])
    assert np.flatnonzero(contact).tolist() == list(range(5, 81))
    assert not np.any(np.array([r.contact[1] for r in recs]))
    assert np.flatnonzero(latched).tolist() == list(range(5, 301))  # stays latched
    assert [r.link for r in recs[5:]] == [1] * 296
    assert {r.phase for r in recs[:5]} == {Phase.FREE}
    assert {r.phase for r in recs[5:]} == {Phase.COLLISION}  # no supervisor: latch → COLLISION
    assert mon.collisions == (CollisionRecord(0.005, (1,), 1),)

    mon.recover(0.3, "operator reset")
    assert not mon.collision
    assert mon.collisions == (CollisionRecord(0.005, (1,), 1, 0.3, "operator reset"),)
    mon.recover(0.3005, "a second call with nothing latched")  # no-op
    assert mon.collisions == (CollisionRecord(0.005, (1,), 1, 0.3, "operator reset"),)

    quiet = drive_at_rest(mon, const(0.0, 0.0), range(301, 401))
    assert not any(r.collision or r.contact.any() for r in quiet)
    assert {r.link for r in quiet} == {0} and {r.phase for r in quiet} == {Phase.FREE}

    # a second push from sample 401 (r starts at ~0.5·e^{−17.5} ≈ 1e-8): latch at 400 + 5
    again = drive_at_rest(mon, const(0.5, 0.0, start=401), range(401, 420))
    assert [r.collision for r in again] == [False] * 4 + [True] * 15
    assert mon.collisions == (
        CollisionRecord(0.005, (1,), 1, 0.3, "operator reset"),  # kept as it was
        CollisionRecord(0.405, (1,), 1),
    )
    # the contact events: [0.005, 0.080] (closed 0.1 s later), and the open one
    mon.finish()
    assert [(e.start_s, e.end_s, e.link, e.collision) for e in mon.events] == [
        (0.005, 0.08, 1, True),
        (0.405, 0.419, 1, True),
    ]


def test_arming_delay_suppresses_contact_and_collision() -> None:
    # r1 > θ from k = 5 (see above), but nothing is flagged before t − t0 >= 10.5 ms: k = 11
    mon = monitor_2r(thresholds=0.1, arming_delay=0.0105)
    recs = drive_at_rest(mon, const(0.5, 0.0), range(20))
    assert all(abs(r.r[0]) > 0.1 for r in recs[5:])
    assert not any(r.contact.any() or r.collision for r in recs[:11])
    assert all(r.contact[0] and r.collision for r in recs[11:])
    assert mon.collisions == (CollisionRecord(0.011, (1,), 1),)


def test_residual_between_the_two_levels_is_contact_without_collision() -> None:
    # θ = 0.1, collision level 2θ = 0.2; τ_ext = 0.15 on joint 2 → r2 → 0.15, in between.
    # Contact from 0.15 (1 − e^{−K k T}) > 0.1: k T > ln(3)/K = 21.97 ms → k = 22.
    mon = monitor_2r(thresholds=0.1, collision_factor=2.0)
    recs = drive_at_rest(mon, const(0.0, 0.15), range(400))
    t = np.arange(400) * DT
    np.testing.assert_allclose(
        [r.r[1] for r in recs], 0.15 * (1 - np.exp(-K * t)), rtol=0, atol=1e-9
    )
    np.testing.assert_allclose([r.r[0] for r in recs], 0.0, rtol=0, atol=1e-12)
    assert np.flatnonzero([r.contact[1] for r in recs]).tolist() == list(range(22, 400))
    assert not any(r.collision for r in recs) and mon.collisions == ()
    assert {r.link for r in recs} == {0} and {r.phase for r in recs} == {Phase.FREE}
    np.testing.assert_array_equal(recs[-1].level, [0.1, 0.1])  # the contact level θ

    # raise τ_ext to 0.3 from sample 400: r2 = 0.3 − 0.15 e^{−K Δt} (r2(0.399) = 0.15 to
    # 1e-9) crosses 0.2 when e^{−K Δt} < 2/3, Δt > ln(1.5)/K = 8.11 ms: 9 samples after
    # t = 0.399, i.e. k = 408
    more = drive_at_rest(mon, const(0.0, 0.3), range(400, 420))
    assert [r.collision for r in more] == [False] * 8 + [True] * 12
    assert mon.collisions == (CollisionRecord(408 * DT, (2,), 2),)
    mon.finish()
    assert len(mon.events) == 1 and mon.events[0].start_s == 0.022
    assert mon.events[0].collision and mon.events[0].link == 2


# -------------------------------------------------------------------------- isolation
@pytest.mark.parametrize("joint", [1, 2])
def test_constant_torque_on_one_joint_isolates_that_link(joint: int) -> None:
    # eq. (8): the last joint whose residual exceeds its threshold; the other residual is 0
    tau = np.zeros(2)
    tau[joint - 1] = 0.5
    mon = monitor_2r(thresholds=0.1)
    recs = drive_at_rest(mon, const(*tau), range(60))
    other = 2 - joint
    assert max(abs(r.r[other]) for r in recs) <= 1e-12
    assert mon.collisions == (CollisionRecord(0.005, (joint,), joint),)
    assert {r.link for r in recs[5:]} == {joint}


def test_isolation_keeps_the_last_link_seen_since_the_latch() -> None:
    # both joints pushed: link 2; then only joint 1 keeps its contact: still link 2 (eq. 8
    # over the latched collision, not only over the current sample)
    mon = monitor_2r(thresholds=0.1)
    both = drive_at_rest(mon, const(0.5, 0.5), range(30))
    assert mon.collisions == (CollisionRecord(0.005, (1, 2), 2),)
    assert both[-1].link == 2
    one = drive_at_rest(mon, const(0.5, 0.0), range(30, 200))
    assert not one[-1].contact[1] and one[-1].contact[0]
    assert {r.link for r in one} == {2}


# ----------------------------------------------------------------------------- copies
def _moving_monitor() -> CollisionMonitor:
    model = Planar2R()
    th = StateThresholds(
        a=(0.05, 0.05), b=(0.01, 0.02), c=(0.001, 0.002), coulomb=(0.02, 0.01), hold_samples=5
    )
    path = StraightPath(np.zeros(2), np.array([1.0, -0.5]), 0.0, 0.5)
    ct = ComputedTorqueController(model, 9.0, 6.0, path.q_goal)
    ctrl = TaskController(model, ct, path, DT)
    return CollisionMonitor(model, K, StateLevels(th), DT, residual_filter=0.004, controller=ctrl)


def test_record_arrays_are_copies() -> None:
    a, b = _moving_monitor(), _moving_monitor()
    rng = np.random.default_rng(7)
    g = a.model.g(Q_STAR)
    for k in range(300):
        # near rest at q* (sensor noise), pushed with 0.5 N·m on joint 1, later on joint 2
        q, qd = Q_STAR + rng.normal(scale=1e-4, size=2), rng.normal(scale=1e-3, size=2)
        tau = g - 0.5 * np.array([50 <= k < 100, 150 <= k < 200])
        ra, rb = a.step(k * DT, q, qd, tau), b.step(k * DT, q.copy(), qd.copy(), tau.copy())
        for name in ("r", "level", "contact"):
            np.testing.assert_array_equal(getattr(ra, name), getattr(rb, name))
        assert (ra.collision, ra.link, ra.phase) == (rb.collision, rb.link, rb.phase)
        assert ra.control is not None and rb.control is not None
        np.testing.assert_array_equal(ra.control.tau, rb.control.tau)
        np.testing.assert_array_equal(ra.control.q_ref, rb.control.q_ref)
        # scribble on everything a's record holds: b is the untouched twin
        ra.r[:] = 1e3
        ra.level[:] = -5.0
        ra.contact[:] = ~ra.contact
        ra.control.tau[:] = 1e6
        ra.control.q_ref[:] = -1e6
    assert a.collisions == b.collisions and a.collisions  # the drive did latch
    assert a.events == b.events


# ------------------------------------------------------------------------- bad input
def test_wrong_shapes_raise_naming_the_argument_and_leave_the_state_alone() -> None:
    mon, ref = monitor_2r(), monitor_2r()
    g = mon.model.g(Q_STAR)
    with pytest.raises(ValueError, match=r"q must have shape \(2,\), got \(3,\)"):
        mon.step(0.0, np.zeros(3), ZERO, g)
    with pytest.raises(ValueError, match="t must be a number"):
        mon.step("0", Q_STAR, ZERO, g)  # type: ignore[arg-type]
    tau = g - np.array([0.2, 0.0])
    for m in (mon, ref):
        m.step(0.0, Q_STAR, ZERO, g)
        m.step(DT, Q_STAR, ZERO, tau)
    with pytest.raises(ValueError, match=r"tau_applied must have shape \(2,\)"):
        mon.step(2 * DT, Q_STAR, ZERO, np.zeros(3))
    with pytest.raises(ValueError, match=r"q must have shape \(2,\)"):
        mon.step(2 * DT, np.zeros((2, 1)), ZERO, tau)
    with pytest.raises(ValueError, match=r"qd must be 2 numbers"):
        mon.step(2 * DT, Q_STAR, ["a", "b"], tau)
    np.testing.assert_array_equal(
        mon.step(2 * DT, Q_STAR, ZERO, tau).r, ref.step(2 * DT, Q_STAR, ZERO, tau).r
    )
    assert mon.faults == () and not mon.collision


@pytest.mark.parametrize(
    ("t", "q", "qd", "tau", "message"),
    [
        (math.nan, None, None, None, "t = nan s is not finite"),
        (DT, None, None, None, r"t = 0.001 s does not follow the previous sample's 0.001 s"),
        (0.5 * DT, None, None, None, "does not follow"),
        (2 * DT, None, [0.0, math.nan], None, r"qd\[2\] = nan is not finite"),
        (2 * DT, None, None, [math.inf, 0.0], r"tau\[1\] = inf is not finite"),
    ],
)
def test_a_faulty_sample_latches_is_kept_and_is_not_integrated(t, q, qd, tau, message) -> None:
    mon, ref = monitor_2r(), monitor_2r()
    g = mon.model.g(Q_STAR)
    tau_ok = g - np.array([0.2, 0.0])
    for m in (mon, ref):
        m.step(0.0, Q_STAR, ZERO, g)
        m.step(DT, Q_STAR, ZERO, tau_ok)
    bad = mon.step(
        t,
        Q_STAR if q is None else np.array(q),
        ZERO if qd is None else np.array(qd),
        tau_ok if tau is None else np.array(tau),
    )
    assert bad.fault is not None and re.search(message, bad.fault), bad.fault
    assert bad.collision and not bad.contact.any() and np.isnan(bad.r).all()
    assert len(mon.faults) == 1 and mon.collisions[0].fault == bad.fault
    assert mon.collisions[0].joints == () and mon.collisions[0].link == 0
    # the faulty sample was skipped: the observer goes on as its twin that never saw it
    np.testing.assert_array_equal(
        mon.step(2 * DT, Q_STAR, ZERO, tau_ok).r, ref.step(2 * DT, Q_STAR, ZERO, tau_ok).r
    )
    assert mon.collision  # latched until recovered


def test_limits_make_impossible_samples_faults() -> None:
    lim = SensorLimits.from_urdf_limits(
        (np.array([-3.0, -3.0]), np.array([3.0, 3.0])), np.array([2.0, 2.0]), np.array([50.0, 50.0])
    )
    mon = CollisionMonitor(Planar2R(), K, ConstantLevels(0.02, 2), DT, limits=lim)
    g = mon.model.g(Q_STAR)
    assert mon.step(0.0, Q_STAR, ZERO, g).fault is None
    cases = [
        (np.array([3.2, 0.0]), ZERO, g, r"q\[1\] = 3.2 rad is outside \[-3.1, 3.1\]"),
        (Q_STAR, np.array([0.0, -3.5]), g, r"qd\[2\] = -3.5 rad/s exceeds ±3"),
        (Q_STAR, ZERO, np.array([1e6, 0.0]), r"tau\[1\] = 1e\+06 N·m exceeds ±100"),
    ]
    for k, (q, qd, tau, message) in enumerate(cases, start=1):
        rec = mon.step(k * DT, q, qd, tau)
        assert rec.fault is not None and re.search(message, rec.fault), rec.fault
    assert len(mon.faults) == 3 and len(mon.collisions) == 1  # one latch, three faults
    assert mon.step(4 * DT, Q_STAR, ZERO, g).fault is None


def test_a_fault_before_the_first_valid_sample_delays_the_start() -> None:
    mon, ref = monitor_2r(), monitor_2r()
    g = mon.model.g(Q_STAR)
    rec = mon.step(0.0, np.array([math.nan, 0.0]), ZERO, g)
    assert rec.fault and rec.collision and mon.observer.state is None
    mon.recover(0.0, "operator")
    for k in range(1, 50):
        tau = g - np.array([0.2, 0.0]) * (k > 10)
        np.testing.assert_array_equal(
            mon.step(k * DT, Q_STAR, ZERO, tau).r, ref.step(k * DT, Q_STAR, ZERO, tau).r
        )


def test_bad_construction_raises() -> None:
    model = Planar2R()
    with pytest.raises(ValueError, match="the levels are for 3 joints, the model has 2"):
        CollisionMonitor(model, K, ConstantLevels(0.1, 3), DT)
    path = StraightPath(np.zeros(2), np.array([1.0, 0.0]))
    ct = ComputedTorqueController(model, 9.0, 6.0, path.q_goal)
    task = HybridTask(HybridGains(2.0, 1.0, 0.01, 0.1, 0.005), f_d=0.1, after="none")
    hybrid = TaskController(model, ct, path, DT, hybrid=task)
    with pytest.raises(ValueError, match="a hybrid task needs a supervisor"):
        CollisionMonitor(model, K, ConstantLevels(0.1, 2), DT, controller=hybrid)
    with pytest.raises(ValueError, match="arming_delay must be >= 0"):
        CollisionMonitor(model, K, ConstantLevels(0.1, 2), DT, arming_delay=-0.1)
    with pytest.raises(ValueError, match="period must be > 0"):
        CollisionMonitor(model, K, ConstantLevels(0.1, 2), 0.0)


# ----------------------------------------------------------------------------- events
def _online_events(t, r, level, factor, merge_gap=0.1) -> list[dict]:
    tracker = EventTracker(r.shape[1], merge_gap)
    out = []
    for tk, rk in zip(t, r, strict=True):
        contact = np.abs(rk) > level
        over = bool(np.any(np.abs(rk) > factor * level))
        e = tracker.update(float(tk), rk, contact, bool(contact.any()), over)
        if e is not None:
            out.append(e.to_dict())
    last = tracker.flush()
    if last is not None:
        out.append(last.to_dict())
    return out


def test_event_tracker_equals_find_events_on_a_hand_made_log() -> None:
    # levels θ = (0.1, 1.0), collision at 2θ; t_k = k ms
    N = 2000
    t = np.arange(N) * 1e-3
    r = np.zeros((N, 2))
    level = np.array([0.1, 1.0])
    # A: joint 1 over at 100..120 and 170..180 (gap 0.05 s: merged); inside the gap joint 1
    #    stays under θ and joint 2 reaches −0.8 (under its own 1.0): that is the event's peak
    r[100:121, 0] = 0.15
    r[121:170, 0] = 0.05
    r[150, 1] = -0.8
    r[170:181, 0] = -0.12
    # B: 0.22 s later; joint 1 at 0.25 (over 2θ: collision), joint 2 at 1.5 (over θ only)
    r[400:411, 0] = 0.25
    r[405, 1] = 1.5
    # C: two samples exactly 0.1 s apart (merged: "gaps of at most merge_gap"), then one
    #    0.101 s after the second (a new event); the 0.9 on joint 2 between is in no event
    r[600, 0] = r[700, 0] = 0.11
    r[750, 1] = 0.9
    r[801, 0] = -0.13
    # D: still open at the end of the log
    r[1990:, 1] = -1.2
    expected = [
        dict(start_s=0.1, end_s=0.18, peak_residual_nm=[0.15, -0.8], link=1, collision=False),
        dict(start_s=0.4, end_s=0.41, peak_residual_nm=[0.25, 1.5], link=2, collision=True),
        dict(start_s=0.6, end_s=0.7, peak_residual_nm=[0.11, 0.0], link=1, collision=False),
        dict(start_s=0.801, end_s=0.801, peak_residual_nm=[-0.13, 0.0], link=1, collision=False),
        dict(start_s=1.99, end_s=1.999, peak_residual_nm=[0.0, -1.2], link=2, collision=False),
    ]
    online = _online_events(t, r, level, 2.0)
    offline = find_events(SimpleNamespace(t=t, r=r), level, 2.0, merge_gap=0.1)
    assert online == expected
    assert offline == expected


def test_event_tracker_equals_find_events_on_random_logs() -> None:
    rng = np.random.default_rng(11)
    for _ in range(5):
        N = 3000
        t = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, N))  # irregular sampling, as real logs
        r = rng.normal(0.0, 0.04, (N, 3)) * (rng.uniform(size=(N, 1)) < 0.01)
        level = np.array([0.05, 0.04, 0.06])
        online = _online_events(t, r, level, 1.5)
        offline = find_events(SimpleNamespace(t=t, r=r), level, 1.5)
        # the draw exercises both splitting and merging (events longer than one sample)
        assert len(offline) > 5 and any(e["end_s"] > e["start_s"] for e in offline)
        assert online == offline


def test_monitor_events_equal_find_events_on_its_own_residual() -> None:
    # pushes of different length and spacing on both joints, at rest (closed form)
    pushes = {(1, 40): (0.3, 0.0), (90, 120): (0.0, -0.4), (300, 330): (0.6, 0.6)}

    def tau_ext(k: int) -> np.ndarray:
        for (a, b), v in pushes.items():
            if a <= k < b:
                return np.array(v)
        return ZERO

    mon = monitor_2r(thresholds=0.1, collision_factor=2.0)
    recs = drive_at_rest(mon, tau_ext, range(600))
    mon.finish()
    t = np.array([r.t for r in recs])
    r = np.array([rec.r for rec in recs])
    offline = find_events(SimpleNamespace(t=t, r=r), np.array([0.1, 0.1]), 2.0)
    assert [e.to_dict() for e in mon.events] == offline
    # first push: 0.3 (1 − e^{−K t}) > 0.1 from k = 9 (ln 1.5 / K = 8.1 ms), then r1 decays
    # under 0.1 by k ≈ 58; the second flags from k = 95 (0.4 (1 − e^{−K t}) > 0.1 after
    # 5.75 ms), 37 ms later: one event, link 2, joint-2 peak negative; the third push starts
    # ≈ 0.16 s after the second one's decay: a second event
    assert len(offline) == 2 and offline[0]["start_s"] == 0.009
    assert offline[0]["link"] == 2 and offline[0]["peak_residual_nm"][1] < -0.1


# ------------------------------------------------------------ what the review asked for
def test_controlled_stop_never_passes_the_goal() -> None:
    from sensorless.core.trajectory import ControlledStop

    path = StraightPath(np.zeros(1), np.ones(1), 0.0, 2.0)
    # at 1.0 s the quintic moves at ṡ = 30·0.25·0.25/2 = 0.9375 /s with s = 0.5 left: a 2 s
    # stop would travel 0.9375 (> 0.5), so it is shortened to 2·0.5/0.9375 = 1.0667 s
    stop = ControlledStop(path, 1.0, 2.0)
    assert stop.duration == pytest.approx(2 * 0.5 / 0.9375, rel=1e-12)
    q = [stop.sample(1.0 + u)[0][0] for u in np.linspace(0.0, 3.0, 301)]
    assert max(q) == pytest.approx(1.0, abs=1e-12) and q[-1] == pytest.approx(1.0, abs=1e-12)
    assert np.all(np.diff(q) >= -1e-15)  # and it never backs up
    short = ControlledStop(path, 1.0, 0.1)  # 0.047 of path: the stop as asked
    assert short.duration == 0.1
    assert short.sample(2.0)[0][0] == pytest.approx(0.5 + 0.9375 * 0.05, rel=1e-12)


def test_recover_puts_the_supervisor_back_to_free() -> None:
    from sensorless.core.supervisor import Supervisor, SupervisorConfig

    model = Planar2R()
    mon = CollisionMonitor(
        model, K, ConstantLevels(0.1, 2), DT, supervisor=Supervisor(SupervisorConfig(), 2, DT)
    )
    recs = drive_at_rest(mon, const(0.0, 0.3, stop=50), range(0, 100))
    # the push ended at 50 ms; r2 = 0.26 e^{−50 (t − 0.05)} is under 0.1 from 69 ms, and the
    # quasi-static window (176 samples) has not yet cleared the episode by itself
    assert recs[-1].collision and recs[-1].phase is Phase.COLLISION and not recs[-1].contact.any()
    mon.recover(0.0995, "operator")
    rec = drive_at_rest(mon, const(0.0, 0.0), range(100, 101))[0]
    assert not rec.collision and rec.phase is Phase.FREE  # phase and latch agree


def test_parts_must_agree_with_the_monitor() -> None:
    from sensorless.core.supervisor import Supervisor, SupervisorConfig

    model, det = Planar2R(), ConstantLevels(0.1, 2)
    with pytest.raises(ValueError, match="supervisor has 3 joints, the model 2"):
        CollisionMonitor(model, K, det, DT, supervisor=Supervisor(SupervisorConfig(), 3, DT))
    with pytest.raises(ValueError, match=r"supervisor period is 0\.01 s"):
        CollisionMonitor(model, K, det, DT, supervisor=Supervisor(SupervisorConfig(), 2, 0.01))


def test_monitor_resets_a_used_detector() -> None:
    th = StateThresholds(a=(0.1, 0.1), b=(1.0, 1.0), c=(0.0, 0.0), coulomb=(0.0, 0.0))
    det = StateLevels(th)
    for k in range(10):  # an earlier session, moving fast
        det.level(k * DT, np.array([5.0, 5.0]))
    mon = CollisionMonitor(Planar2R(), K, det, DT)
    rec = mon.step(0.0, Q_STAR, ZERO, ZERO)
    fresh = StateLevels(th).level(0.0, ZERO)
    np.testing.assert_array_equal(rec.level, fresh)  # no peak held over from before


def test_hybrid_waits_for_a_trusted_direction() -> None:
    from sensorless.core.supervisor import Supervisor, SupervisorConfig

    model = Planar2R()
    ct = ComputedTorqueController(model, 9.0, 6.0, Q_STAR)
    task = HybridTask(HybridGains(2.0, 1.0, 0.01, 0.1, r_min=0.5), f_d=0.1, after="none")
    ctl = TaskController(model, ct, StraightPath(Q_STAR, Q_STAR), DT, hybrid=task)
    sup = Supervisor(SupervisorConfig(), 2, DT)
    mon = CollisionMonitor(model, K, ConstantLevels(0.1, 2), DT, supervisor=sup, controller=ctl)
    # a push of 0.3 N·m: over the 0.1 N·m threshold, under r_min = 0.5: HYBRID by the
    # supervisor, yet the law has no direction it may trust: computed torque goes on
    recs = drive_at_rest(mon, const(0.0, 0.3), range(0, 400))
    assert recs[-1].phase is Phase.HYBRID
    assert all(r.control is not None and r.control.s is None for r in recs)


def test_numpy_scalars_are_numbers() -> None:
    mon = CollisionMonitor(Planar2R(), np.float32(50.0), ConstantLevels(0.1, 2), np.float32(1e-3))
    rec = mon.step(np.float64(0.0), Q_STAR, ZERO, mon.model.g(Q_STAR))
    assert rec.fault is None and mon.period == pytest.approx(1e-3)


def test_a_fault_on_the_first_sample_still_applies_the_reaction() -> None:
    model = Planar2R()
    path = StraightPath(Q_STAR, Q_STAR + np.array([0.5, 0.5]), 0.0, 1.0)
    ct = ComputedTorqueController(model, 100.0, 20.0, path.q_goal)
    ctrl = TaskController(model, ct, path, DT, on_collision="stop2", stop_time=0.05)
    mon = CollisionMonitor(model, K, ConstantLevels(0.1, 2), DT, controller=ctrl)
    rec = mon.step(0.0, np.array([math.nan, 0.0]), ZERO, model.g(Q_STAR))
    assert rec.fault and rec.collision
    rec = mon.step(DT, Q_STAR, ZERO, model.g(Q_STAR))
    assert rec.collision
    late = mon.step(0.5, Q_STAR, ZERO, model.g(Q_STAR))  # the stop holds the reference still
    np.testing.assert_allclose(late.command().q_ref, rec.command().q_ref, atol=1e-3)


def test_a_failed_construction_does_not_claim_the_detector() -> None:
    th = StateThresholds(a=(0.1, 0.1), b=(0.0, 0.0), c=(0.0, 0.0), coulomb=(0.1, 0.1))
    det = StateLevels(th)
    with pytest.raises(ValueError, match="K must be > 0"):
        CollisionMonitor(Planar2R(), -1.0, det, DT)
    first = CollisionMonitor(Planar2R(), K, det, DT)  # the retry works
    with pytest.raises(ValueError, match="serves another CollisionMonitor"):
        CollisionMonitor(Planar2R(), K, det, DT)  # while the first one lives
    assert first.levels is det


def test_history_is_a_ring_buffer_with_every_one_counted() -> None:
    """A session of any length runs in bounded memory: the monitor keeps the last
    ``history`` faults and collisions, and counts all of them."""
    model = Planar2R()
    mon = CollisionMonitor(model, 50.0, ConstantLevels(0.1, 2), 1e-3, history=3)
    z = np.zeros(2)
    for k in range(7):  # a nan torque: a sensor fault, latched once until recovered
        mon.step(k * 1e-3, z, z, np.array([math.nan, 0.0]))
        mon.recover(k * 1e-3, "test")
    assert len(mon.faults) == 3 and mon.faults[-1].t_s == pytest.approx(6e-3)
    assert len(mon.collisions) == 3 and mon.last_collision is mon.collisions[-1]
    assert mon.counts == {"events": 0, "collisions": 7, "faults": 7}
    with pytest.raises(ValueError, match=r"history must be an integer >= 1"):
        CollisionMonitor(model, 50.0, ConstantLevels(0.1, 2), 1e-3, history=0)
