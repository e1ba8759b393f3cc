"""Real-time factor of the paper scenario (simulated seconds per wall second).

Prints, measured in the same run:
* the full closed loop (plant RK4 + sensors + observer + detector + supervisor + controllers
  + logging) on the 20 s paper scenario;
* the plant alone under zero torque at the scenario's step (the share the integrator costs);
* a baseline: the plant alone with plain RK4 at 0.1 ms, the issue's reference loop;
* per-sample cost of each core object, to show what bounds the loop.

Run: ``make bench`` (or ``.venv/bin/python benchmarks/bench_paper_2r.py``). Not a test.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from sensorless.core.control import ComputedTorqueController
from sensorless.core.observer import MomentumObserver
from sensorless.core.planar2r import Planar2R
from sensorless.sim.plant import Planar2RPlant
from sensorless.sim.runner import run
from sensorless.sim.scenario import load_scenario

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "paper_2r.toml"


def _plant_rtf(seconds: float, h: float, scenario) -> float:
    model = Planar2R(scenario.robot.planar2r)
    plant = Planar2RPlant(model, scenario.obstacles, np.zeros(2), np.zeros(2), h)
    period = scenario.simulation.control_period
    t0 = time.perf_counter()
    for _ in range(round(seconds / period)):
        plant.step(np.zeros(2), period)
    return seconds / (time.perf_counter() - t0)


def _per_call_us(fn, n: int = 20000) -> float:
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n * 1e6


def main() -> None:
    sc = load_scenario(SCENARIO)
    t0 = time.perf_counter()
    run(sc)
    wall = time.perf_counter() - t0
    loop_rtf = sc.simulation.duration / wall
    plant_rtf = _plant_rtf(5.0, sc.plant.step, sc)
    baseline_rtf = _plant_rtf(2.0, 1e-4, sc)
    print(f"closed loop, 20 s paper run     : {wall:6.2f} s wall, {loop_rtf:7.1f}x real time")
    h_ms = sc.plant.step * 1e3
    print(f"plant only, RK4 h={h_ms:.2f} ms       : {plant_rtf:7.1f}x real time")
    print(f"baseline plant, RK4 h=0.10 ms   : {baseline_rtf:7.1f}x real time")
    print(f"ratio closed loop / baseline    : {loop_rtf / baseline_rtf:7.2f}")

    model = Planar2R(sc.robot.planar2r)
    q, qd, tau = np.array([1.2, -0.5]), np.array([0.3, -0.2]), np.array([0.1, 0.02])
    obs = MomentumObserver(model, 50.0)
    obs.reset(0.0, q, qd)
    clock = {"t": 0.0}

    def observer_update() -> None:
        clock["t"] += 1e-3
        obs.update(clock["t"], q, qd, tau)

    ct = ComputedTorqueController(model, 9.0, 6.0, np.array([1.5, 0.0]))
    raw = _per_call_us(lambda: (model.M(q) @ qd, model.alpha(q, qd)))
    print("per-sample costs [µs]:")
    print(f"  raw model calls M q̇ + α       : {raw:6.2f}")
    print(f"  MomentumObserver.update       : {_per_call_us(observer_update):6.2f}")
    print(f"  ComputedTorqueController      : {_per_call_us(lambda: ct.update(q, qd)):6.2f}")
    plant_us = 1e6 / plant_rtf * sc.simulation.control_period
    print(f"  one control period of plant   : {plant_us:6.2f}")


if __name__ == "__main__":
    main()
