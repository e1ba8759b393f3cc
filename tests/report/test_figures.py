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


@pytest.mark.parametrize("n", [1, 2, 7])
def test_figure_set_for_any_joint_count(paper: Scenario, n: int) -> None:
    # the figures read the scenario's name, robot kind and obstacles; a URDF scenario has no
    # planar extras, so any joint count goes with it
    sc = paper if n == 2 else load_scenario(PANDA)
    figs = figures(sc, RunResult(_log(n), (), (), 0, 1.0))
    assert {"residuals.png", "joint_velocities.png", "torques.png", "contact_force.png"} <= set(
        figs
    )
    assert len(figs["residuals.png"].axes) == n
    assert "force_norm.png" not in figs  # no switch: no hybrid figures
    assert ("stroboscopic.png" in figs) == (n == 2)  # the paper's Fig. 2: planar arm only
