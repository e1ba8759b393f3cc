"""Every serial arm shipped in example-robot-data, as its stock URDF with meshes: a hit
scenario made by `sensorless scenario new` completes, detects within 5 ms at the generated
thresholds, never names a link beyond the one hit, and its summary has no crash path.

Arms that cannot be used, and why (none of example-robot-data's serial arms is left out):
the humanoids, legged robots, hands and mobile bases are not serial arms with a fixed base.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from sensorless.report.summary import summarize
from sensorless.robots import example_robot_data_urdf
from sensorless.sim.generate import new_scenario
from sensorless.sim.mujoco_plant import MujocoPlant
from sensorless.sim.runner import build_model, run
from sensorless.sim.scenario import scenario_from_dict

ARMS = {
    "ur3": "ur_description/urdf/ur3_robot.urdf",
    "ur5": "ur_description/urdf/ur5_robot.urdf",
    "ur10": "ur_description/urdf/ur10_robot.urdf",
    "kinova": "kinova_description/robots/kinova.urdf",  # continuous joints, DAE meshes
    "xarm7": "xarm_description/urdf/xarm7.urdf",
    "z1": "z1_description/urdf/z1.urdf",
    "so100": "so_arm_description/urdf/so100.urdf",
    "so101": "so_arm_description/urdf/so101.urdf",
    "panda": "panda_description/urdf/panda.urdf",  # STL collision meshes, fingers locked
}


def _hit(rel: str) -> dict:
    gen = new_scenario("example-robot-data:" + rel, Path("."), seed=0)
    sc = scenario_from_dict(tomllib.loads(gen.text), Path("."))
    res = run(sc)
    s = summarize(sc, res, build_model(sc))
    s["placed_link"] = gen.placement.link
    s["thresholds"] = list(sc.detection.thresholds)
    return s


@pytest.mark.parametrize("arm", ARMS)
def test_mujoco_matches_pinocchio_on_the_stock_urdf(arm: str) -> None:
    from sensorless.core.pinocchio_model import PinocchioModel

    urdf = example_robot_data_urdf(ARMS[arm])
    model = PinocchioModel(urdf)
    rng = np.random.default_rng(1)
    q, qd = rng.uniform(-1, 1, model.n), rng.uniform(-1, 1, model.n)
    plant = MujocoPlant(urdf, [], q, qd)
    assert plant.model.ngeom > 0  # the meshes are there
    np.testing.assert_allclose(plant.inertia(), model.M(q), atol=1e-12)
    np.testing.assert_allclose(plant.bias(), model.nle(q, qd), atol=1e-11)


@pytest.mark.parametrize("arm", ARMS)
def test_generated_hit_is_detected_within_5_ms(arm: str) -> None:
    """Up to about 30 s per arm alone (so101; more beside another worker): `scenario new`
    simulates the free move, its rescaling and each hit it tries in MuJoCo, then the hit
    itself is run (one arm per test, so that the workers share them)."""
    s = _hit(ARMS[arm])
    assert s["true_link"] == s["placed_link"]  # the link the generator aimed at
    assert s["false_alarms"] == 0
    assert s["detection_delay_s"] is not None and 0.0 <= s["detection_delay_s"] <= 0.005
    assert 1 <= s["isolated_link"] <= s["true_link"]  # eq. (8) never names a later link
    assert s["quasi_static_contact"]  # the stop leaves the link resting on the obstacle
    assert s["saturated_s"] == 0.0
    # isolation by location: the true link explains the residual, or the summary says that
    # no single frictionless contact does (the UR5's wrist hit: 16 % of ‖r‖ left on every
    # link; MuJoCo collides with the convex hull of the wrist's mesh, the candidates sample
    # the mesh itself)
    if s["isolation_location_set"]:
        assert s["true_link"] in s["isolation_location_set"]
    else:
        assert (
            s["isolated_link_location"] == 0 and "no link's surface" in s["isolation_location_note"]
        )
        assert s["isolated_link_combined"] == s["isolated_link"]
