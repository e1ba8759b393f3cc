"""The URDF's limits: a command beyond the effort limit saturates, the observer is given the
saturated torque (what the drive delivers), and the summary says how long and where."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from sensorless.core.observer import run_observer
from sensorless.report.summary import summarize
from sensorless.sim.runner import build_model, run
from sensorless.sim.scenario import load_scenario

FREE = Path(__file__).resolve().parents[2] / "scenarios" / "panda" / "free_motion.toml"


def test_effort_saturation_is_what_the_observer_sees_and_is_reported() -> None:
    sc = load_scenario(FREE)
    fast = dataclasses.replace(sc.motion, move_time=0.3)  # 6.7× faster: joint 3 needs > 87 N·m
    sc = dataclasses.replace(
        sc, motion=fast, simulation=dataclasses.replace(sc.simulation, duration=0.8)
    )
    model = build_model(sc)
    res = run(sc)
    s = summarize(sc, res, model)
    L = res.log
    lim = model.effort_limit
    assert np.all(np.abs(L.tau) <= lim + 1e-12)  # what the plant received
    assert np.abs(L.tau_cmd[:, 2]).max() > lim[2]  # what the controller asked
    assert s["saturated_joints"] == [3] and 0.01 < s["saturated_s"] < 0.2
    assert s["velocity_limit_ratio"] > 1.0  # and the URDF's velocity limit is exceeded
    # the residual over the applied torque stays small (the MuJoCo step's error at speed);
    # had the observer been given the command it would read the saturation as a collision
    assert s["false_alarms"] == 0 and max(s["residual_free_max_nm"]) < 0.5
    r_cmd = run_observer(model, np.array(sc.observer.K), L.t, L.q, L.qd, L.tau_cmd)
    assert np.abs(r_cmd).max() > 10.0


def test_no_saturation_without_effort_limits() -> None:
    sc = load_scenario(FREE)
    fast = dataclasses.replace(sc.motion, move_time=0.3)
    robot = dataclasses.replace(sc.robot, effort_limits=False)
    sc = dataclasses.replace(
        sc, motion=fast, robot=robot, simulation=dataclasses.replace(sc.simulation, duration=0.5)
    )
    s = summarize(sc, run(sc), build_model(sc))
    assert s["saturated_s"] == 0.0 and s["saturated_joints"] == []
