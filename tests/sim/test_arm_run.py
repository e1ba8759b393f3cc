"""The Panda in MuJoCo: one contact scenario per link the geometry allows, and the n-joint
hybrid law holding contact, against the bands of the URDF/MuJoCo issue.

All references are MuJoCo's (contact torque through eq. 7, contact point and force); the
scenarios use model-exact sensing (exact q, q̇), for which the issue states its bounds.
"""

from __future__ import annotations

import dataclasses
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from sensorless.config import ConfigError
from sensorless.report.summary import summarize
from sensorless.sim.runner import build_model, run
from sensorless.sim.scenario import load_scenario

# its module fixtures are expensive runs: one worker runs the whole module (make test: xdist)
pytestmark = pytest.mark.xdist_group("arm_run")

PANDA = Path(__file__).resolve().parents[2] / "scenarios" / "panda"
LINKS = (3, 4, 5, 6, 7)  # generate.py finds no fast, clean hit for links 1, 2 in this motion
THRESHOLD = 0.5  # N·m, detection.thresholds of every Panda scenario
# eq. (8) names the last joint whose residual crosses its threshold. For these hits the
# contact normal passes close to the axes of the joints between that one and the link hit
# (the peak of eq. 7 of MuJoCo's contact torque, per joint, is in the comment):
ISOLATED = {
    3: 2,  # joint 3: 0.00 N·m (the normal meets joint 3's axis)
    4: 2,  # joints 3, 4: 0.33, 0.00 N·m (the normal meets joint 4's axis)
    5: 4,  # joint 5: 0.16 N·m
    6: 4,  # joints 5, 6: 0.11, 0.00 N·m
    7: 7,  # joint 7: 0.56 N·m: the hit has a moment arm about its own joint
}


def _summary(path: Path) -> dict:
    sc = load_scenario(path)
    res = run(sc)
    s = summarize(sc, res, build_model(sc))
    s["peak_r_ref_nm"] = np.abs(res.log.r_ref).max(axis=0).tolist()
    return s


@pytest.fixture(scope="module")
def summaries() -> dict[str, dict]:
    names = [f"panda_link{k}" for k in LINKS] + ["panda_hybrid", "free_motion"]
    with ProcessPoolExecutor(2) as pool:
        out = pool.map(_summary, [PANDA / f"{n}.toml" for n in names])
    return dict(zip(names, out, strict=True))


@pytest.mark.parametrize("link", LINKS)
def test_detection_and_isolation(summaries, link: int) -> None:
    s = summaries[f"panda_link{link}"]
    assert s["true_link"] == link and s["false_alarms"] == 0
    assert 0.0 <= s["detection_delay_s"] <= 0.005  # issue: ≤ 5 ms at 0.5 N·m
    iso = ISOLATED[link]
    assert s["isolated_link"] == iso
    # the numeric reason: the true torque of every joint after iso stays under threshold,
    # that of joint iso crosses it
    peaks = s["peak_r_ref_nm"]
    assert peaks[iso - 1] > THRESHOLD
    assert all(p < THRESHOLD for p in peaks[iso:link])
    if iso < link:
        assert "moment arm" in s["isolation_note"]
    # isolation by contact location over every link's surface names the link hit
    assert s["isolated_link_location"] == link and link in s["isolation_location_set"]


@pytest.mark.parametrize("link", LINKS)
def test_residual_accuracy(summaries, link: int) -> None:
    s = summaries[f"panda_link{link}"]
    assert max(s["residual_free_max_nm"]) <= s["residual_free_bound_nm"]
    assert s["residual_error_max_nm"] <= 0.02  # against eq. (7) of MuJoCo's contact torque


# link 3's hit: only joints 1, 2 feel it (its normal meets joint 3's axis), and two torques
# cannot give a 3-D force: the summary says it is not identified (None), which is right
@pytest.mark.parametrize("link", LINKS[1:])
def test_identification_in_quasi_static_contact(summaries, link: int) -> None:
    s = summaries[f"panda_link{link}"]
    assert s["quasi_static_contact"] and s["contact_force_n"] > 2.0
    assert s["force_error_rel"] is not None and s["force_error_rel"] <= 0.05
    if s["location_identifiable"]:
        assert s["location_error_m"] <= 0.03


def test_link3_force_is_not_identified_from_two_torques(summaries) -> None:
    s = summaries["panda_link3"]
    assert s["quasi_static_contact"] and s["force_error_rel"] is None


def test_location_identified_where_the_normal_misses_the_axes(summaries) -> None:
    # links 6 and 7 are hit off their joint axes: the residual alone locates the contact
    for link in (6, 7):
        s = summaries[f"panda_link{link}"]
        assert s["location_identifiable"] and s["location_error_m"] <= 0.03


def test_free_motion_has_no_contact_and_no_alarm(summaries) -> None:
    s = summaries["free_motion"]
    assert s["contact_onset_s"] is None and s["detection_s"] is None
    assert max(s["residual_free_max_nm"]) <= s["residual_free_bound_nm"] < 0.5


def test_hybrid_holds_contact_and_regulates_force(summaries) -> None:
    s = summaries["panda_hybrid"]
    assert s["switch_s"] is not None and s["contact_lost"] is False
    assert s["f_error_rel"] <= 0.10  # issue: within ±10 % of f_d in MuJoCo
    assert s["f_peak_to_peak_rel"] <= 0.20  # settled: ±10 % around the mean


def test_free_motion_error_is_first_order_in_the_mujoco_step() -> None:
    sc = load_scenario(PANDA / "free_motion.toml")
    errs = []
    for h in (1e-3, 2.5e-4):
        sim = dataclasses.replace(sc.simulation, duration=1.2)
        plant = dataclasses.replace(sc.plant, step=h)
        errs.append(np.abs(run(dataclasses.replace(sc, simulation=sim, plant=plant)).log.r).max())
    assert errs[0] / errs[1] == pytest.approx(4.0, rel=0.25)


def test_bad_arm_scenarios(tmp_path: Path) -> None:
    text = (PANDA / "free_motion.toml").read_text(encoding="utf-8")
    bad = tmp_path / "bad.toml"
    bad.write_text(
        text.replace("K = [500.0, 500.0, 500.0, 500.0, 500.0, 500.0, 500.0]", "K = [500.0]")
    )
    with pytest.raises(ConfigError, match=r"observer\.K must have 7 entries"):
        load_scenario(bad)
    bad.write_text(text.replace('type = "sphere"', 'type = "cone"'))
    with pytest.raises(
        ConfigError, match=r"obstacles\[0\].type must be 'circle', 'sphere' or 'box'"
    ):
        load_scenario(bad)
    bad.write_text(text.replace("example-robot-data:panda_description", "nowhere"))
    with pytest.raises(ConfigError, match=r"robot\.urdf: no file"):
        load_scenario(bad)
    bad.write_text(text.replace("radius = 0.05", "radius = inf"))
    with pytest.raises(ConfigError, match=r"obstacles\[0\]\.radius must be finite"):
        load_scenario(bad)
    bad.write_text(text.replace("stiffness = 1000.0", "stiffness = inf"))  # inf: a fixed sphere
    assert load_scenario(bad).obstacles[0].stiffness == float("inf")
    bad.write_text(text.replace('on_collision = "stop2"', 'on_collision = "panic"'))
    with pytest.raises(ConfigError, match=r"free_motion\.on_collision must be one of"):
        load_scenario(bad)
