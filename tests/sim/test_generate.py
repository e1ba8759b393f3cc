"""The scenario generator's sweep test against a brute-force distance over the swept cloud."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sensorless.core.pinocchio_model import PinocchioModel
from sensorless.core.surfaces import candidate_jacobians, joint_placements, surface_candidates
from sensorless.robots import example_robot_data_urdf
from sensorless.sim.generate import _Sweep

FINGERS = {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}


def _panda() -> PinocchioModel:
    return PinocchioModel(example_robot_data_urdf("panda_description/urdf/panda.urdf"), FINGERS)


def test_joint_placements_move_the_candidates_where_their_jacobians_put_them() -> None:
    panda = _panda()
    cand = surface_candidates(panda, None, 4, spacing=0.03)
    qs = np.random.default_rng(0).uniform(-1.0, 1.0, (5, panda.n))
    R, t = joint_placements(panda, qs, 4)
    for k, q in enumerate(qs):
        P = candidate_jacobians(panda, q, cand)[0]
        np.testing.assert_allclose(cand.points @ R[k].T + t[k], P, atol=1e-12)
        np.testing.assert_allclose(R[k].T @ R[k], np.eye(3), atol=1e-12)


def test_sweep_is_the_brute_force_distance_to_the_swept_cloud() -> None:
    """Whether a point comes within reach of another link anywhere along the path, asked in
    each link's frame, equals the minimum over every swept point in the world."""
    panda = _panda()
    rng = np.random.default_rng(1)
    others = [surface_candidates(panda, None, j, spacing=0.03) for j in (2, 3)]
    q0 = rng.uniform(-1.0, 1.0, panda.n)
    qs = q0 + np.linspace(0.0, 1.0, 12)[:, None] * rng.uniform(-0.5, 0.5, panda.n)
    cloud = np.vstack([candidate_jacobians(panda, q, c)[0] for c in others for q in qs])
    reach = 0.055
    sweep = _Sweep(panda, qs, others, reach)
    # points near the cloud and far from it: both answers occur
    X = cloud[rng.choice(len(cloud), 200)] + rng.normal(0.0, 0.05, (200, 3))
    truth = np.array([np.min(np.linalg.norm(cloud - x, axis=1)) <= reach for x in X])
    assert 20 < truth.sum() < 180
    np.testing.assert_array_equal([sweep.near(x) for x in X], truth)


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
