"""Plant integration and contact geometry: energy, contact law, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sensorless.core.planar2r import Planar2R
from sensorless.sim.contact import contact_state
from sensorless.sim.obstacles import CircleObstacle
from sensorless.sim.plant import Planar2RPlant


def _energy_drift(plant: Planar2RPlant, seconds: float, h: float = 1e-4) -> float:
    e0 = plant.energy()
    worst = 0.0
    for _ in range(round(seconds / 1e-3)):
        plant.h = h
        plant.step(np.zeros(2), 1e-3)
        worst = max(worst, abs(plant.energy() - e0))
    return worst / abs(e0)


def test_energy_conserved_in_passive_free_swing(model: Planar2R) -> None:
    plant = Planar2RPlant(model, (), np.array([2.0, -1.5]), np.array([0.0, 3.0]))
    # RK4 at 0.1 ms: relative energy error ~ (ω h)^4 ≪ 1e-9 over 2 s
    assert _energy_drift(plant, 2.0) < 1e-9


def test_energy_conserved_with_elastic_contact(model: Planar2R) -> None:
    # the swing hits a stiff-ish disc: kinetic + gravity + spring energy is conserved; the
    # kink of the force at first contact costs O(h²) once, hence the looser bound
    disc = CircleObstacle(center=(0.19, -0.33), radius=0.1, stiffness=200.0)
    plant = Planar2RPlant(model, (disc,), np.array([0.0, 0.0]), np.array([4.0, 0.0]), 1e-4)
    touched = False
    e0 = plant.energy()
    worst = 0.0
    for _ in range(1500):
        plant.step(np.zeros(2), 1e-3)
        touched |= plant.contact().n_contacts > 0
        worst = max(worst, abs(plant.energy() - e0))
    assert touched
    assert worst / abs(e0) < 1e-6


def test_contact_point_and_force_geometry(model: Planar2R) -> None:
    # link 2 horizontal along y = 0 from x = l1; a disc below it at x = 0.35, depth 1 cm
    disc = CircleObstacle(center=(0.35, -0.09), radius=0.1, stiffness=50.0)
    q = np.array([np.pi / 2, 0.0])
    c = contact_state(model, (disc,), q, np.zeros(2))
    assert c.link == 2 and c.n_contacts == 1
    assert c.d == pytest.approx(0.35 - model.params.l1, abs=1e-15)
    np.testing.assert_allclose(c.point, [0.35, 0.0], atol=1e-15)
    assert c.penetration == pytest.approx(0.01, abs=1e-15)
    assert c.normal_force == pytest.approx(0.5, abs=1e-13)
    assert c.angle == pytest.approx(math.pi / 2, abs=1e-15)
    # τ_c = J_cᵀ F with F = +0.5 ŷ at the contact point (eq. 2)
    J = model.jacobian(q, 2, c.d)
    np.testing.assert_allclose(c.tau_c, J.T @ np.array([0.0, 0.5]), atol=1e-15)


def test_contact_damping_never_pulls(model: Planar2R) -> None:
    disc = CircleObstacle(center=(0.35, -0.09), radius=0.1, stiffness=50.0, damping=100.0)
    q = np.array([np.pi / 2, 0.0])
    leaving = contact_state(model, (disc,), q, np.array([1.0, 0.0]))  # link moving up, away
    entering = contact_state(model, (disc,), q, np.array([-0.1, 0.0]))
    assert leaving.normal_force == 0.0
    assert entering.normal_force > 0.5


def test_bad_obstacle_and_substeps(model: Planar2R) -> None:
    with pytest.raises(ValueError, match="stiffness must be > 0"):
        CircleObstacle(center=(0.0, 0.0), radius=0.1, stiffness=0.0)
    with pytest.raises(ValueError, match="radius"):
        CircleObstacle(center=(0.0, 0.0), radius=-0.1, stiffness=1.0)
    plant = Planar2RPlant(model, (), np.zeros(2), np.zeros(2))
    with pytest.raises(ValueError, match="whole number of plant steps"):
        plant.step(np.zeros(2), 1.2e-3)  # h = 0.5 ms
