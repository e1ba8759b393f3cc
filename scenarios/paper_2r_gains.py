"""How the computed-torque gains of scenarios/paper_2r.toml were chosen (the paper states none).

    .venv/bin/python scenarios/paper_2r_gains.py      # about 12 min on 2 cores

Per joint ``Kp = ω²``, ``Kd = 2ζω`` (decoupled second-order error dynamics). The paper gives two
instants of the run; each fixes the gains of the joint it depends on:

* Joint 1 moves the arm to the obstacle; joint 2 stays at 0 until the contact (computed torque
  decouples it). ``ζ₁ = 1`` (no overshoot of the set point) and ``ω₁`` is solved so that the
  linear loop with the velocity filter brings the stretched arm to the circle at
  ``t_c − δ``: ``t_c = 0.795 s`` is the paper's *detection*, ``δ = 22 ms`` the detection delay
  measured at the paper's encoders, K and threshold (studies/paper_2r/roc.toml, README).
* Joint 2's gains shape only the contact phase, which the paper describes by ``t_sw = 4.133 s``.
  ``(ω₂, ζ₂)`` is the point of the grid below with the smallest worst-case ``|t_sw − 4.133|``
  over encoder seeds: first over seeds 0–7 on the whole grid, then over seeds 0–19 for the
  best ``FINALISTS`` of it (the timeline band of tests/sim/test_paper_run.py is over 20
  seeds), so a choice that hits the paper in one seed only loses.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import statistics
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from sensorless.report.paper import PAPER, straight_arm_contact_q1, timeline_omega_1
from sensorless.sim.runner import build_model, run
from sensorless.sim.scenario import Scenario, load_scenario

SCENARIO = Path(__file__).with_name("paper_2r.toml")
DETECTION_DELAY = 0.022  # s, measured (README, "The paper's 2R" ROC: 22 ms with the gains before
# this criterion, 22.5 ms re-measured with its result, which moves ω1 by 0.1 %)
OMEGA_2 = (5.0, 6.0, 7.0, 8.0, 9.0)  # rad/s
ZETA_2 = (0.25, 0.3, 0.35, 0.4, 0.45)
SEEDS = tuple(range(8))
ALL_SEEDS = tuple(range(20))
FINALISTS = 5


def omega_1(sc: Scenario) -> float:
    model = build_model(sc)
    q_c = straight_arm_contact_q1(model, sc.obstacles[0])
    return timeline_omega_1(
        PAPER["detection_s"] - DETECTION_DELAY, q_c, sc.motion.q_goal[0],
        sc.sensors.velocity_filter,
    )  # fmt: skip


def switch_s(args: tuple[float, float, float, int]) -> float:
    w1, w2, z2, seed = args
    sc = load_scenario(SCENARIO)
    fm = dataclasses.replace(sc.free_motion, Kp=(w1 * w1, w2 * w2), Kd=(2 * w1, 2 * z2 * w2))
    sim = dataclasses.replace(sc.simulation, duration=8.0)
    sc = dataclasses.replace(sc, free_motion=fm, simulation=sim)
    t_sw = run(sc, seed=seed).switch_time
    return t_sw if t_sw is not None else math.inf


def worst_case(
    w1: float, grid: list[tuple[float, float]], seeds: tuple[int, ...]
) -> list[tuple[float, float, float, list[float]]]:
    """``(worst |t_sw − t_sw,paper|, ω₂, ζ₂, t_sw per seed)`` for each grid point, printed."""
    jobs = [(w1, w2, z2, s) for (w2, z2) in grid for s in seeds]
    with ProcessPoolExecutor(2) as pool:
        t = list(pool.map(switch_s, jobs))
    rows = []
    for i, (w2, z2) in enumerate(grid):
        ts = t[i * len(seeds) : (i + 1) * len(seeds)]
        worst = max(abs(x - PAPER["switch_s"]) for x in ts)
        rows.append((worst, w2, z2, ts))
        print(f"omega_2 = {w2:4.1f}  zeta_2 = {z2:4.2f}  seeds {seeds[0]}-{seeds[-1]}:"
              f" t_sw {min(ts):.3f}-{max(ts):.3f}, median {statistics.median(ts):.3f},"
              f" worst |dt| {worst:.3f}", flush=True)  # fmt: skip
    return rows


def main() -> None:
    sc = load_scenario(SCENARIO)
    w1 = omega_1(sc)
    print(f"joint 1: omega_1 = {w1:.4f} rad/s -> Kp1 = {w1 * w1:.4f}, Kd1 = {2 * w1:.4f}")
    rows = worst_case(w1, list(itertools.product(OMEGA_2, ZETA_2)), SEEDS)
    finalists = [(w2, z2) for _, w2, z2, _ in sorted(rows)[:FINALISTS]]
    print(f"finalists over seeds {ALL_SEEDS[0]}-{ALL_SEEDS[-1]}:")
    worst, w2, z2, _ = min(worst_case(w1, finalists, ALL_SEEDS))
    print(f"chosen: omega_2 = {w2} rad/s, zeta_2 = {z2} -> Kp2 = {w2 * w2:.4f},"
          f" Kd2 = {2 * z2 * w2:.4f} (worst |t_sw - {PAPER['switch_s']}| = {worst:.3f} s"
          f" over {len(ALL_SEEDS)} seeds)")  # fmt: skip


if __name__ == "__main__":
    main()
