"""Shared fixtures: the paper's 2R model and scenario."""

from __future__ import annotations

from pathlib import Path

import pytest

from sensorless.core.planar2r import Planar2R
from sensorless.sim.scenario import Scenario, load_scenario

ROOT = Path(__file__).resolve().parents[1]
PAPER_SCENARIO = ROOT / "scenarios" / "paper_2r.toml"


@pytest.fixture(scope="session")
def model() -> Planar2R:
    return Planar2R()


@pytest.fixture(scope="session")
def paper() -> Scenario:
    return load_scenario(PAPER_SCENARIO)
