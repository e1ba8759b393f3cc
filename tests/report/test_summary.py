"""The summary numbers on small hand-made logs, each expected value counted by hand.

Every log here has ``T_s = 1 ms`` (the paper scenario's), so sample ``k`` is at
``t = k ms``; the paper scenario arms detection at 0.15 s, has a supervisor dwell of 0.175 s,
identifies over the last 0.3 s without a switch and starts the hybrid statistics 6 s after
the switch (so never, in these 1 s logs).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sensorless.core.monitor import CollisionRecord
from sensorless.core.planar2r import Planar2R
from sensorless.report.summary import (
    HYBRID_KEYS,
    count_episodes,
    first_latch,
    identification_window,
    summarize,
)
from sensorless.sim.runner import RunLog, RunResult
from sensorless.sim.scenario import Scenario

TS = 1e-3


def columns(N: int, n: int = 2) -> dict[str, np.ndarray]:
    """A contact-free, residual-free log of ``N`` samples (level 0.02 N·m) to edit."""
    c: dict[str, np.ndarray] = {
        k: np.zeros((N, n))
        for k in ("q", "qd", "q_meas", "qd_meas", "q_ref", "tau", "tau_cmd", "tau_c", "r", "r_ref")
    }
    c["level"] = np.full((N, n), 0.02)
    c["contact_point"] = np.full((N, 3), np.nan)
    c["contact_force"] = np.zeros((N, 3))
    c.update({k: np.full(N, np.nan) for k in ("f", "f_d", "s", "s_d")})
    c.update(
        {
            k: np.zeros(N, dtype=np.int64)
            for k in ("phase", "collision", "link", "contact_link", "saturated")
        }
    )
    return c


def runlog(c: dict[str, np.ndarray]) -> RunLog:
    N = c["r"].shape[0]
    return RunLog(t=np.arange(N, dtype=float) * TS, **c)


def result(c: dict[str, np.ndarray], *collisions: CollisionRecord) -> RunResult:
    return RunResult(runlog(c), tuple(collisions), (), 0, 0.0)


# ----------------------------------------------------------------------- count_episodes
@pytest.mark.parametrize(
    ("mask", "episodes"),
    [
        ([], 0),
        ([False], 0),
        ([True], 1),
        ([True] * 5, 1),
        ([True, True, False, True, False, False, True, True, True], 3),  # starts with one
        ([False, True, False, True, False, True], 3),  # ends with one
        ([0, 1, 1, 0, 2], 2),  # any truthy value
    ],
)
def test_count_episodes(mask: list, episodes: int) -> None:
    assert count_episodes(np.array(mask)) == episodes


# -------------------------------------------------------------------------- first_latch
@pytest.mark.parametrize(
    ("collision", "expected"),
    [
        ([0, 0, 0, 0], None),
        ([0, 0, 1, 1, 0, 1], slice(2, 4)),  # to the recovery, not the second latch
        ([1, 1, 1], slice(0, 3)),  # latched from the first sample to the end
        ([0, 1, 1, 1], slice(1, 4)),
        ([1, 0, 0, 0], slice(0, 1)),
    ],
)
def test_first_latch(collision: list[int], expected: slice | None) -> None:
    c = columns(len(collision))
    c["collision"][:] = collision
    assert first_latch(runlog(c)) == expected


# ---------------------------------------------------------------- identification_window
def test_identification_window_without_a_switch_is_the_last_0_3_s(paper: Scenario) -> None:
    L = runlog(columns(1001))
    # 0.3 s / 1 ms = 300 samples: 701 … 1000
    np.testing.assert_array_equal(identification_window(paper, L, None), np.arange(701, 1001))


def test_identification_window_of_a_run_shorter_than_the_window(paper: Scenario) -> None:
    L = runlog(columns(201))  # 0.2 s < 0.3 s: the whole run is the window
    np.testing.assert_array_equal(identification_window(paper, L, None), np.arange(201))


@pytest.mark.parametrize(
    "k_sw",
    [500, 800, 200, 700],
)
def test_identification_window_is_the_dwell_before_the_switch(paper: Scenario, k_sw) -> None:
    # [t_sw − 0.175 s, t_sw): the 175 samples k_sw − 175 … k_sw − 1
    L = runlog(columns(1001))
    w = identification_window(paper, L, float(L.t[k_sw]))
    np.testing.assert_array_equal(w, np.arange(k_sw - 175, k_sw))


# ---------------------------------------------------------------------------- summarize
def test_summary_of_a_run_with_false_alarms_a_hit_and_a_lost_contact(
    paper: Scenario, model: Planar2R
) -> None:
    c = columns(1001)
    r, level = c["r"], c["level"]
    r[100:105, 0] = 0.05  # over 0.02, but before the 0.15 s arming: not an alarm
    r[200:210, 0] = 0.03  # alarm 1
    r[250:252, 1] = -0.035  # alarm 2
    r[300, 0] = r[301, 1] = 0.025  # alarm 3: consecutive samples, either joint, one episode
    r[350] = level[350]  # exactly at the level: not over it
    r[600:, 1] = 0.08  # in contact: not an alarm
    c["contact_link"][600:801] = 2  # onset at 0.6 s on link 2, lost after 0.8 s
    c["collision"][605:701] = 1  # first latch 0.605 s, recovered at 0.701 s
    c["collision"][751:] = 1  # a second latch, which the isolation must ignore
    c["link"][605:611], c["link"][611:701], c["link"][751:] = 1, 2, 1
    c["phase"][605:] = 1
    c["r_ref"][:] = r
    c["r_ref"][650, 1] -= 0.0125  # |r − r_ref| in contact: 0.0125 N·m at most
    c["r_ref"][900, 0] = 0.5  # out of contact: does not count
    c["tau"][:, 0] = 0.3
    c["tau"][123, 1] = -1.75
    res = result(
        c,
        CollisionRecord(0.605, (2,), 2, 0.701, "supervisor"),
        CollisionRecord(0.751, (1,), 1),
    )
    s = summarize(paper, res, model)
    assert s["scenario"] == "paper_2r" and s["seed"] == 0 and s["plant"] == "rk4"
    assert s["contact_onset_s"] == 0.6 and s["true_link"] == 2
    assert s["detection_s"] == 0.605
    assert s["detection_delay_s"] == 0.005  # 0.605 − 0.6
    assert s["false_alarms"] == 3
    assert s["isolated_link"] == 2  # max of link over 605…700 (1, then 2)
    assert s["isolation_note"] == "isolated link is the contacted link"
    # armed free motion is 0.15 s ≤ t < 0.6 s: joint 1 peaks at 0.03, joint 2 at 0.035
    assert s["residual_free_max_nm"] == [0.03, 0.035]
    assert s["residual_free_bound_nm"] is None  # rk4 plant: no MuJoCo bound
    assert s["residual_error_max_nm"] == 0.0125
    assert s["switch_s"] is None and all(s[k] is None for k in HYBRID_KEYS)
    assert s["contact_lost"] is True  # no switch: contact lost after the detection
    # last 0.3 s: samples 701…1000, with the contact lost from 801: no identification
    assert s["identification_window_s"] == [0.701, 1.0]
    assert s["quasi_static_contact"] is False
    assert "no quasi-static contact" in s["identification_note"]
    assert s["max_abs_tau_nm"] == 1.75


def _switch_log(N: int = 1001) -> dict[str, np.ndarray]:
    # contact on link 1 from 0.4 s (a bounce at 0.450…0.455 s), latch at 0.402 s, switch to
    # the hybrid phase at 0.8 s
    c = columns(N)
    c["contact_link"][400:] = 1
    c["contact_link"][450:456] = 0
    c["r"][400:, 0] = 0.1
    c["r_ref"][:] = c["r"]
    c["collision"][402:] = 1
    c["link"][402:] = 1
    c["phase"][402:] = 1
    c["phase"][800:] = 2
    return c


def test_summary_with_a_switch_holding_contact(paper: Scenario, model: Planar2R) -> None:
    c = _switch_log()
    s = summarize(paper, result(c, CollisionRecord(0.402, (1,), 1)), model)
    assert s["contact_onset_s"] == 0.4 and s["true_link"] == 1
    assert s["detection_delay_s"] == 0.002  # 0.402 − 0.4
    assert s["false_alarms"] == 0 and s["isolated_link"] == 1
    assert s["switch_s"] == 0.8
    assert s["contact_lost"] is False  # the bounce is before the switch: it does not count
    assert all(s[k] is None for k in HYBRID_KEYS)  # 0.8 + 6 s is past the end
    # [0.8 − 0.175, 0.8): samples 625…799, all in contact on link 1
    assert s["identification_window_s"] == [0.625, 0.799]
    assert s["quasi_static_contact"] is True
    assert s["identification_note"] == "eq. (9): on link 1 only d1·F_y is identifiable"
    assert s["identified_contact_distance_m"] is None


def test_summary_with_a_switch_then_a_lost_contact(paper: Scenario, model: Planar2R) -> None:
    c = _switch_log()
    c["contact_link"][900] = 0  # one sample without contact after the switch
    s = summarize(paper, result(c, CollisionRecord(0.402, (1,), 1)), model)
    assert s["contact_lost"] is True


def test_summary_without_contact(paper: Scenario, model: Planar2R) -> None:
    c = columns(1001)
    c["r"][100:103, 0] = 0.05  # unarmed
    c["r"][500:510, 1] = 0.03
    c["r"][900, 0] = -0.03  # without contact the whole run counts: 2 alarms
    s = summarize(paper, result(c), model)
    assert s["contact_onset_s"] is None and s["true_link"] == 0
    assert s["detection_s"] is None and s["detection_delay_s"] is None
    assert s["false_alarms"] == 2
    assert s["isolated_link"] == 0 and s["isolation_note"] is None
    assert s["residual_free_max_nm"] == [0.03, 0.03]
    assert s["residual_error_max_nm"] is None
    assert s["contact_lost"] is None  # neither a latch nor a switch
    assert s["quasi_static_contact"] is False
    assert s["max_abs_tau_nm"] == 0.0


def test_summary_of_a_latch_without_contact(paper: Scenario, model: Planar2R) -> None:
    c = columns(1001)
    c["r"][500:, 1] = 0.05
    c["collision"][500:], c["link"][500:], c["phase"][500:] = 1, 2, 1
    s = summarize(paper, result(c, CollisionRecord(0.5, (2,), 2)), model)
    assert s["detection_s"] == 0.5 and s["detection_delay_s"] is None  # no onset
    assert s["false_alarms"] == 1  # the latched episode itself, 0.5 s … end
    assert s["isolated_link"] == 2 and s["isolation_note"] is None  # no true link
    assert s["contact_lost"] is True  # no contact at any sample of the latch


def test_summary_of_a_run_shorter_than_the_identification_window(
    paper: Scenario, model: Planar2R
) -> None:
    s = summarize(paper, result(columns(101)), model)
    assert s["identification_window_s"] == [0.0, 0.1]
    assert not math.isnan(s["max_abs_tau_nm"])
