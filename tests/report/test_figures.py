"""The figure set works for any number of joints (a 1-joint arm once crashed it: a single
Axes is not an array) and only with the paper's extra figures where their data exist."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sensorless.report.figures import figures
from sensorless.sim.runner import RunLog, RunResult
from sensorless.sim.scenario import Scenario, load_scenario

from conftest import ROOT

PANDA = ROOT / "scenarios" / "panda" / "panda_link7.toml"


def _log(n: int, N: int = 50) -> RunLog:
    t = np.arange(N) * 1e-3
    z = np.zeros((N, n))
    nan1 = np.full(N, math.nan)
    ints = np.zeros(N, dtype=np.int64)
    return RunLog(
        t=t, q=z, qd=z, q_meas=z, qd_meas=z, q_ref=z, tau=z, tau_cmd=z, tau_c=z, r=z, r_ref=z,
        level=np.full((N, n), 0.1), phase=ints, collision=ints, link=ints, contact_link=ints,
        saturated=ints,
        contact_point=np.full((N, 3), math.nan), contact_force=np.zeros((N, 3)),
        f=np.zeros(N), f_d=nan1, s=nan1, s_d=nan1,
    )  # fmt: skip


ONE_JOINT = """
name = "one_joint"
[robot]
urdf = "{urdf}"
locked_joints = {{ joint2 = 0.0 }}
[plant]
kind = "mujoco"
step = 0.0005
[simulation]
duration = 0.05
control_period = 0.001
q0 = [0.0]
[motion]
q_goal = [0.1]
[sensors]
velocity = "exact"
[observer]
K = [50.0]
[detection]
thresholds = [0.02]
[free_motion]
Kp = [9.0]
Kd = [6.0]
[[obstacles]]
type = "sphere"
center = [2.0, 2.0, 2.0]
radius = 0.05
stiffness = 100.0
"""


@pytest.mark.parametrize("n", [1, 2, 7])
def test_figure_set_for_any_joint_count(paper: Scenario, n: int, tmp_path) -> None:
    # a 1-joint arm (the shipped 2R URDF with its elbow locked), the paper's 2R, the Panda
    from sensorless.robots import PLANAR_2R_URDF

    one = tmp_path / "one.toml"
    one.write_text(ONE_JOINT.format(urdf=PLANAR_2R_URDF))
    sc = {1: lambda: load_scenario(one), 2: lambda: paper, 7: lambda: load_scenario(PANDA)}[n]()
    figs = figures(sc, RunResult(_log(n), (), (), 0, 1.0))
    assert {"residuals.png", "joint_velocities.png", "torques.png", "contact_force.png"} <= set(
        figs
    )
    assert len(figs["residuals.png"].axes) == n
    assert "force_norm.png" not in figs  # no switch: no hybrid figures
    assert ("stroboscopic.png" in figs) == (n == 2)  # the paper's Fig. 2: planar arm only
    assert ("stroboscopic_3d.png" in figs) == (n != 2)  # URDF arms: the 3-D view


def test_figures_refuse_a_log_of_another_robot(paper: Scenario) -> None:
    with pytest.raises(ValueError, match="the log has 7 joints, the scenario 2"):
        figures(paper, RunResult(_log(7), (), (), 0, 1.0))
