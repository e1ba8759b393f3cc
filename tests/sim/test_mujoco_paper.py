"""``plant.kind = "mujoco"`` runs the paper's 2R scenario; its summary agrees with the
own RK4 plant within tolerances stated (and explained) here.

Why they differ at all: MuJoCo's obstacle is a sphere of 10 g on a spring mount of the
paper's K_c (a massless spring cannot be built from MuJoCo's contact, which is a soft
constraint, not a spring), it integrates with semi-implicit Euler at 0.1 ms instead of RK4,
and both plants log the contact torque as its mean over the control period. The impact therefore
differs in its first milliseconds (momentum goes into the obstacle's mass), which moves the
detection by a few samples and the time the arm needs to settle, while every quasi-static
quantity (set by K_c, the gains and the geometry) must agree closely.
"""

from __future__ import annotations

import dataclasses
from concurrent.futures import ProcessPoolExecutor

import pytest

from sensorless.report.summary import summarize
from sensorless.sim.runner import build_model, run
from sensorless.sim.scenario import PlantConfig, load_scenario

from conftest import PAPER_SCENARIO

# its module fixtures are expensive runs: one worker runs the whole module (make test: xdist)
pytestmark = pytest.mark.xdist_group("mujoco_paper")


def _summary(kind: str) -> dict:
    paper = load_scenario(PAPER_SCENARIO)
    step = 1e-4 if kind == "mujoco" else paper.plant.step
    sc = dataclasses.replace(paper, plant=PlantConfig(kind, step))
    return summarize(sc, run(sc), build_model(sc))


@pytest.fixture(scope="module")
def both() -> tuple[dict, dict]:
    with ProcessPoolExecutor(2) as pool:
        own, mj = pool.map(_summary, ["rk4", "mujoco"])
    return own, mj


def test_same_events(both) -> None:
    own, mj = both
    assert mj["contact_onset_s"] == pytest.approx(own["contact_onset_s"], abs=0.002)  # free motion
    assert mj["detection_s"] == pytest.approx(own["detection_s"], abs=0.010)  # impact differs
    assert mj["false_alarms"] == 0 and mj["isolated_link"] == own["isolated_link"] == 2
    assert 2.5 <= mj["switch_s"] <= 6.0  # settling depends on the impact: the paper's band
    assert mj["contact_lost"] is False


def test_same_quasi_static_contact(both) -> None:
    own, mj = both
    assert mj["f_mean"] == pytest.approx(own["f_mean"], rel=0.01)  # both regulate to f_d
    assert mj["s_rms_error"] == pytest.approx(own["s_rms_error"], rel=0.2)
    assert mj["normal_force_mean"] == pytest.approx(own["normal_force_mean"], rel=0.03)
    assert mj["true_normal_force_n"] == pytest.approx(own["true_normal_force_n"], rel=0.03)
    assert mj["identified_contact_distance_m"] == pytest.approx(
        mj["true_contact_distance_m"], abs=0.01
    )
    assert mj["identified_normal_force_n"] == pytest.approx(mj["true_normal_force_n"], rel=0.05)


def test_free_motion_residual_same_noise_level(both) -> None:
    own, mj = both  # the same encoders and filter dominate; the plant changes it by < 10 %
    for a, b in zip(own["residual_free_max_nm"], mj["residual_free_max_nm"], strict=True):
        assert b == pytest.approx(a, rel=0.1)
