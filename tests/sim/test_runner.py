"""The one runner: sample alignment against a scripted plant, divergence, determinism.

The scripted plant is a pair of decoupled point inertias ``m_i q̈_i = τ_i + τ_c,i`` (the
observer gets the same model through ``build_model``), integrated exactly under each
zero-order-hold torque. For it the observer's mean contact torque over a sample is exactly
the applied contact torque, so the residual, the runner's ``r_ref`` and the closed form
``F (1 − e^{−K (t − t_c)})`` of eq. (7) for a step ``F`` at ``t_c`` must all agree.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from sensorless.core.planar2r import Planar2R
from sensorless.robots import PLANAR_2R_URDF
from sensorless.sim import runner
from sensorless.sim.obstacles import SphereObstacle
from sensorless.sim.plant import Planar2RPlant, PlantTruth, SimulationDiverged
from sensorless.sim.runner import build_plant, run
from sensorless.sim.scenario import Scenario, SensorConfig, load_scenario

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
NAN3 = np.full(3, math.nan)


def shortened(sc: Scenario, duration: float) -> Scenario:
    return dataclasses.replace(sc, simulation=dataclasses.replace(sc.simulation, duration=duration))


# ------------------------------------------------------------------- scripted plant
class PointInertias:
    """RobotModel of decoupled inertias: ``M = diag(m)``, ``C = 0``, ``g = 0``."""

    def __init__(self, m: np.ndarray) -> None:
        self.m = np.asarray(m, dtype=float)
        self.n = self.m.size

    def M(self, q):
        return np.diag(self.m)

    def C(self, q, qd):
        return np.zeros((self.n, self.n))

    def g(self, q):
        return np.zeros(self.n)

    def momentum(self, q, qd):
        return self.m * qd

    def nle(self, q, qd):
        return np.zeros(self.n)

    def alpha(self, q, qd):
        return np.zeros(self.n)


class ScriptedPlant:
    """The Plant protocol for :class:`PointInertias`, exact under a held torque; a contact
    torque ``F`` acts over every step that starts at or after sample ``k_c`` (the contact
    is on link 2 from then on). Every ``step`` call is recorded."""

    def __init__(self, m: np.ndarray, F: np.ndarray, k_c: int, q0: np.ndarray) -> None:
        self.m, self.F, self.k_c = np.asarray(m, float), np.asarray(F, float), k_c
        self.n = self.m.size
        self._q, self._qd = np.array(q0, float), np.zeros(self.n)
        self._k, self._t = 0, 0.0
        self._tau_c = np.zeros(self.n)
        self.calls: list[tuple[float, np.ndarray, float]] = []
        self.states: list[tuple[np.ndarray, np.ndarray]] = [(self.q, self.qd)]

    @property
    def t(self) -> float:
        return self._t

    @property
    def q(self) -> np.ndarray:
        return self._q.copy()

    @property
    def qd(self) -> np.ndarray:
        return self._qd.copy()

    def step(self, tau: np.ndarray, duration: float) -> None:
        self.calls.append((self._t, np.array(tau, dtype=float), duration))
        self._tau_c = self.F.copy() if self._k >= self.k_c else np.zeros(self.n)
        a = (np.asarray(tau) + self._tau_c) / self.m
        h = duration
        self._q = self._q + self._qd * h + 0.5 * a * h * h
        self._qd = self._qd + a * h
        self._k += 1
        self._t += duration
        self.states.append((self.q, self.qd))

    def truth(self) -> PlantTruth:
        touching = self._k >= self.k_c
        return PlantTruth(self._tau_c.copy(), 2 if touching else 0, NAN3.copy(), np.zeros(3), 0)


M_POINT = np.array([0.02, 0.01])  # kg·m²
F_C = np.array([0.0, 0.1])  # N·m on joint 2
K_C = 300  # contact from t_c = 0.3 s


@pytest.fixture(scope="module")
def scripted(paper: Scenario) -> tuple[Scenario, ScriptedPlant, runner.RunResult]:
    # the paper's loop (K = 50, θ = 0.02, arming 0.15 s, CT to (π/2, 0), supervisor) with
    # exact sensing, 0.6 s, on the scripted plant
    sc = dataclasses.replace(shortened(paper, 0.6), sensors=SensorConfig(velocity="exact"))
    plant = ScriptedPlant(M_POINT, F_C, K_C, np.array(sc.simulation.q0))
    mp = pytest.MonkeyPatch()
    mp.setattr(runner, "build_model", lambda scenario: PointInertias(M_POINT))
    mp.setattr(runner, "build_plant", lambda scenario: plant)
    try:
        result = run(sc)
    finally:
        mp.undo()
    return sc, plant, result


def test_scripted_plant_detection_at_the_expected_sample(scripted) -> None:
    _, _, res = scripted
    L = res.log
    # r2 = 0.1 (1 − e^{−50 j 1e-3}) j samples after the onset: 0.0181 at j = 4, 0.0221 at
    # j = 5 against θ = 0.02 → latch at k = 300 + 5; joint 1 has no contact torque: link 2
    assert res.detection_time == pytest.approx(0.305, abs=1e-12)
    assert np.flatnonzero(L.collision).tolist() == list(range(305, L.t.size))
    assert res.collisions[0].joints == (2,) and res.collisions[0].link == 2
    assert set(L.link[305:].tolist()) == {2}
    assert np.flatnonzero(L.contact_link).tolist() == list(range(K_C, L.t.size))
    assert res.events[0].start_s == pytest.approx(0.305, abs=1e-12)


def test_scripted_plant_r_ref_is_eq7_of_the_injected_torque(scripted) -> None:
    sc, _, res = scripted
    L = res.log
    K = np.array(sc.observer.K)
    t_c = K_C * sc.simulation.control_period
    expected = np.where(
        (L.t >= t_c - 1e-12)[:, None], F_C * (1.0 - np.exp(-np.outer(L.t - t_c, K))), 0.0
    )
    np.testing.assert_allclose(L.r_ref, expected, rtol=0, atol=1e-12)
    # the mean contact torque over [t_{k−1}, t_k]: F from k = k_c + 1
    np.testing.assert_array_equal(L.tau_c[: K_C + 1], 0.0)
    np.testing.assert_array_equal(
        L.tau_c[K_C + 1 :], np.broadcast_to(F_C, L.tau_c[K_C + 1 :].shape)
    )
    # and the observer sees exactly that (point inertias: no model error)
    np.testing.assert_allclose(L.r, L.r_ref, rtol=0, atol=1e-10)


def test_scripted_plant_received_the_logged_torques(scripted) -> None:
    sc, plant, res = scripted
    L = res.log
    Ts = sc.simulation.control_period
    N = L.t.size
    assert N == 601 and len(plant.calls) == N - 1  # no step after the last sample
    for k, (t_start, tau, duration) in enumerate(plant.calls):
        assert t_start == pytest.approx(L.t[k], abs=1e-12)  # held over [t_k, t_k+1]
        assert duration == Ts
        np.testing.assert_array_equal(tau, L.tau[k])
    # the log's state at t_k is the plant's before the torque of sample k acted
    np.testing.assert_array_equal(L.q, [s[0] for s in plant.states])
    np.testing.assert_array_equal(L.qd, [s[1] for s in plant.states])
    np.testing.assert_array_equal(L.q_meas, L.q)  # exact sensing
    # and that state is the exact integral of the logged torques plus the contact torque
    a = (L.tau[:-1] + L.tau_c[1:]) / M_POINT
    np.testing.assert_allclose(L.qd[1:], L.qd[:-1] + a * Ts, rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        L.q[1:], L.q[:-1] + L.qd[:-1] * Ts + 0.5 * a * Ts**2, rtol=0, atol=1e-12
    )
    assert not np.all(L.tau == 0.0)


# ------------------------------------------------------------------------ divergence
def test_planar2r_plant_diverges_with_simulation_diverged() -> None:
    plant = Planar2RPlant(Planar2R(), (), np.zeros(2), np.zeros(2))
    with pytest.raises(SimulationDiverged, match="not finite"):
        plant.step(np.array([1e200, 1e200]), 1e-3)


def test_planar2r_plant_diverges_and_keeps_its_last_finite_state() -> None:
    plant = Planar2RPlant(Planar2R(), (), np.zeros(2), np.zeros(2))
    plant.step(np.zeros(2), 1e-3)  # at rest at the downward equilibrium: stays there
    with pytest.raises(SimulationDiverged, match=r"not finite by t = 0\.002000 s"):
        plant.step(np.array([1e200, 1e200]), 1e-3)
    assert plant.t == pytest.approx(1e-3, abs=1e-15)
    np.testing.assert_array_equal(plant.q, [0.0, 0.0])
    np.testing.assert_array_equal(plant.qd, [0.0, 0.0])


def _panda_plant():
    return build_plant(load_scenario(SCENARIOS / "panda" / "panda_link7.toml"))


def _planar_plant():
    far = SphereObstacle((5.0, 0.0, 5.0), 0.1, 50.0, 0.0, 0.01)
    from sensorless.sim.mujoco_plant import MujocoPlant

    return MujocoPlant(PLANAR_2R_URDF, [far], np.zeros(2), np.zeros(2), timestep=5e-4)


@pytest.mark.parametrize("make", [_panda_plant, _planar_plant], ids=["panda", "planar_2r"])
def test_mujoco_plant_diverges_without_a_log_file(make, tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    plant = make()
    for _ in range(3):
        plant.step(np.zeros(plant.n), 1e-3)
    # the time of the diverging step, not of the state MuJoCo resets to (t = 0)
    with pytest.raises(SimulationDiverged, match=r"MuJoCo diverged by t = 0\.004000 s"):
        plant.step(np.full(plant.n, 1e200), 1e-3)
    assert list(tmp_path.iterdir()) == []  # no MUJOCO_LOG.TXT (nor anything else)


def test_a_diverging_run_names_the_cause_and_the_fix() -> None:
    sc = load_scenario(SCENARIOS / "paper_2r.toml")
    stiff = replace(shortened(sc, 1.0), obstacles=(replace(sc.obstacles[0], stiffness=1e12),))
    with pytest.raises(
        SimulationDiverged,
        match=r"t = 0\.7\d+ s.*Cause: obstacles\[0\]:"
        r" stiffness 1e\+12 N/m.*set plant\.step <= 2\.1e-08 s",
    ):
        run(stiff)


# ----------------------------------------------------------------------- determinism
def _columns_bytes(res: runner.RunResult) -> dict[str, bytes]:
    return {k: v.tobytes() for k, v in res.log.columns().items()}


def test_arm_run_is_bit_identical_for_the_same_seed() -> None:
    sc = shortened(load_scenario(SCENARIOS / "panda" / "panda_link7.toml"), 1.3)
    a, b = run(sc), run(sc)
    assert a.detection_time is not None  # the 1.3 s include the link-7 hit (1.106 s)
    assert _columns_bytes(a) == _columns_bytes(b)
    assert a.collisions == b.collisions and a.events == b.events


def test_paper_run_with_encoders_depends_only_on_the_seed(paper: Scenario) -> None:
    sc = shortened(paper, 1.0)
    assert sc.sensors.counts_per_turn and sc.sensors.random_offsets
    a, b, c = run(sc, seed=5), run(sc, seed=5), run(sc, seed=6)
    assert (a.seed, b.seed, c.seed) == (5, 5, 6)
    assert _columns_bytes(a) == _columns_bytes(b)
    assert a.collisions == b.collisions and a.events == b.events
    # another seed: another encoder grid offset, so other readings from the first sample
    assert not np.array_equal(a.log.q_meas[0], c.log.q_meas[0])
    assert not np.array_equal(a.log.q_meas, c.log.q_meas)
