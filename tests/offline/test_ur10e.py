"""The real UR10e logs (examples/ur10e/data, from Mamedov & Mikhel 2020): cross-validated
thresholds, the four hand pushes, and what the model is worth.

Split, two folds (each calibrates on some static and some moving files, checks the rest):
  A: calibrate on static p1–p3 + moving 20_02_05, 20_02_06; hold out p4, p5 + moving 20_02_12
  B: calibrate on static p3–p5 + moving 20_02_12; hold out p1, p2 + moving 20_02_05, 20_02_06
The push times come from the data set's description (pushes start near 1.9, 4.65, 8.3, 11.9 s).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sensorless.offline.analysis import find_events, torque_prediction_rms
from sensorless.offline.calibration import CalibrationSettings, calibrate, false_alarm_time
from sensorless.offline.robot import load_robot
from sensorless.offline.signals import signals

EX = Path(__file__).resolve().parents[2] / "examples" / "ur10e"
DATA = EX / "data"
STATIC = [f"static_pose_p{i}.csv" for i in range(1, 6)]
MOVING = [
    "moving_20_02_05-20sec_12harm.csv",
    "moving_20_02_06-20sec_10harm.csv",
    "moving_20_02_12-50sec_12harm.csv",
]
FOLDS = {
    "A": (STATIC[:3] + MOVING[:2], STATIC[3:] + MOVING[2:]),
    "B": (STATIC[2:] + MOVING[2:], STATIC[:2] + MOVING[:2]),
}
PUSH_STARTS = (1.9, 4.65, 8.3, 11.9)


@pytest.fixture(scope="module")
def setup():
    cfg = load_robot(EX / "robot.toml")
    model = cfg.build_model()
    runs = {f: signals(cfg, model, DATA / f) for f in STATIC + MOVING}
    push = signals(cfg, model, DATA / "collision_push_pose_1.csv")
    th = {
        name: calibrate(cfg, model, [runs[f] for f in cal], CalibrationSettings())
        for name, (cal, _) in FOLDS.items()
    }
    return cfg, runs, push, th


@pytest.mark.parametrize("fold", sorted(FOLDS))
def test_held_out_contact_free_logs_give_no_event(setup, fold: str) -> None:
    _, runs, _, th = setup
    for f in FOLDS[fold][1]:
        s = runs[f]
        assert (
            find_events(s, th[fold].levels(s.qd, s.qdd, s.load), th[fold].collision_factor) == []
        ), f


@pytest.mark.parametrize("fold", sorted(FOLDS))
def test_every_push_found_and_nothing_between(setup, fold: str) -> None:
    _, _, push, th = setup
    events = find_events(
        push, th[fold].levels(push.qd, push.qdd, push.load), th[fold].collision_factor
    )
    assert len(events) == 4
    for e, t0 in zip(events, PUSH_STARTS, strict=True):
        assert 0.0 <= e["start_s"] - t0 <= 0.5  # detection delay after the nominal start
        assert e["end_s"] - e["start_s"] < 2.0
        assert 1 <= e["link"] <= 6


def test_abrupt_stop_at_the_end_of_a_fast_trajectory_is_not_a_contact(setup) -> None:
    # the end of each moving file is an abrupt stop from speed; the held-out files of both
    # folds cover all three: the state-dependent level stays above the residual there
    _, runs, _, th = setup
    for fold, (_, held) in FOLDS.items():
        for f in (h for h in held if h.startswith("moving")):
            s = runs[f]
            last = s.t >= s.t[-1] - 3.0
            level = th[fold].levels(s.qd, s.qdd, s.load)
            assert np.all(np.abs(s.r[last]) <= level[last]), (fold, f)


def test_state_dependent_beats_constant_at_rest(setup) -> None:
    # at rest the level is the stiction band plus a small model term, far below what the
    # constant per joint must be to pass the moving files (its worst sample is in motion)
    _, runs, _, th = setup
    cal = [runs[f] for f in FOLDS["A"][0]]
    const = 1.5 * np.max(np.abs(np.concatenate([s.r for s in cal])), axis=0)
    s = runs["static_pose_p4.csv"]
    rest_level = th["A"].levels(s.qd, s.qdd, s.load).max(axis=0)
    assert np.all(rest_level <= const + 1e-9)
    assert false_alarm_time(s, th["A"].levels(s.qd, s.qdd, s.load)) == 0.0


def test_friction_and_identified_inertias_each_improve_the_torque_prediction(setup) -> None:
    cfg = setup[0]
    f = DATA / MOVING[2]
    rms = {
        (fr, idf): torque_prediction_rms(cfg, f, friction=fr, identified=idf)
        for fr in (False, True)
        for idf in (False, True)
    }
    assert rms[(True, True)][0] < rms[(False, True)][0] / 4  # joint 1: friction dominates
    assert np.all(rms[(True, True)] < rms[(False, True)])
    assert rms[(True, True)][1] < rms[(True, False)][1]  # joint 2: identified inertias help
    assert rms[(True, True)].sum() < rms[(True, False)].sum()
