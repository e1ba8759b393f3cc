"""Real-time factor of the Panda closed loop in MuJoCo with the observer in the loop, next to
MuJoCo stepping alone (same model, same steps) measured in the same run.

Run: ``.venv/bin/python benchmarks/bench_mujoco_panda.py``. Not a test.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import mujoco

from sensorless.sim.mujoco_plant import MujocoPlant
from sensorless.sim.runner import build_plant, run
from sensorless.sim.scenario import load_scenario

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "panda" / "panda_link7.toml"


def main() -> None:
    base = load_scenario(SCENARIO)
    print("plant step  closed loop (RTF)  MuJoCo alone (RTF)  loop cost / MuJoCo cost")
    for h in (2.5e-4, 5e-4, 1e-3):
        sc = dataclasses.replace(base, plant=dataclasses.replace(base.plant, step=h))
        res = run(sc)
        duration = float(res.log.t[-1])
        rtf_loop = duration / res.wall_time
        plant = build_plant(sc)
        assert isinstance(plant, MujocoPlant)
        steps = round(duration / h)
        t0 = time.perf_counter()
        for _ in range(steps):
            mujoco.mj_step(plant.model, plant.data)
        rtf_mj = duration / (time.perf_counter() - t0)
        print(f"{h * 1e3:7.2f} ms  {rtf_loop:14.1f}x  {rtf_mj:16.1f}x  {rtf_mj / rtf_loop:12.1f}")


if __name__ == "__main__":
    main()
