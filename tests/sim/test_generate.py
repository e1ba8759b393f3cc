"""The scenario generator: its hits are the hit placer's, and MuJoCo confirms them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest


def test_a_generated_hit_is_the_placer_s_and_mujoco_touches_the_link_first(tmp_path) -> None:
    """The generator places its sphere with the scenario's own hit placer: the same motion
    with a ``[hit]`` table at the generated hit time puts the sphere in the same place, and
    MuJoCo's first contact in the written scenario is with the chosen link."""
    import tomllib

    from sensorless.sim.generate import GAP, new_scenario
    from sensorless.sim.hits import resolve_hit
    from sensorless.sim.runner import run
    from sensorless.sim.scenario import scenario_from_dict

    gen = new_scenario("example-robot-data:panda_description/urdf/panda_collision.urdf",
                       tmp_path, speed=0.4)  # fmt: skip
    p = gen.placement
    # on the plan the asked speed, to the 4 decimals of the move time the file writes
    assert p.speed == pytest.approx(0.4, rel=1e-4)
    doc = tomllib.loads(gen.text)
    sc = scenario_from_dict(doc, tmp_path)
    fraction = (p.t_hit - sc.motion.t_start) / sc.motion.move_time
    doc["hit"] = {"link": p.link, "time": fraction, "gap": GAP, "speed": 0.4}
    for point in np.arange(0.0, 1.0, 0.01):  # the rank the generator settled on is among them
        doc["hit"]["point"] = float(point)
        placed = resolve_hit(scenario_from_dict(doc, tmp_path, place_hit=False))
        if np.allclose(placed.obstacles[0].center, p.center, atol=1e-6):
            break
    else:
        raise AssertionError("no [hit] point puts the sphere where the generator did")
    assert placed.motion.move_time == pytest.approx(sc.motion.move_time, rel=1e-4)
    log = run(sc).log
    first = np.flatnonzero(log.contact_link)[0]
    assert log.contact_link[first] == p.link
    assert log.t[first] == pytest.approx(p.onset, abs=1e-9)


def test_a_relative_urdf_is_planned_on_the_arm_the_scenario_file_names(tmp_path, monkeypatch):
    """``--urdf robots/arm.urdf`` from the working folder, ``--out out/x.toml``: the file names
    ``../robots/arm.urdf`` and the hit is planned on that same arm, not on one the rewritten
    path would find from the working folder (none here: the input was refused)."""
    from sensorless import cli
    from sensorless.robots import PLANAR_2R_URDF
    from sensorless.sim.scenario import load_scenario

    work = tmp_path / "sn2"
    (work / "robots").mkdir(parents=True)
    (work / "robots" / "arm.urdf").write_text(Path(PLANAR_2R_URDF).read_text())
    monkeypatch.chdir(work)
    code = cli.main(["scenario", "new", "--urdf", "robots/arm.urdf", "--out", "out/x.toml"])
    assert code == 0
    sc = load_scenario(work / "out" / "x.toml")
    assert sc.urdf == (work / "robots" / "arm.urdf").resolve()
