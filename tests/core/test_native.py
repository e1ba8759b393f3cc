"""The native core (``sensorless._native``) against independent references.

* The O(n) pass for ``p``, ``Cᵀq̇`` and ``g`` against Pinocchio's ``crba``, Coriolis matrix
  and generalized gravity, and ``Cᵀq̇`` against the derivative of the kinetic energy
  ``∂T/∂q`` (Pinocchio's ``computeKineticEnergy``, 8th-order central differences), to
  1e-12, on the Panda, the UR10e (identified links, armature, payload, load-dependent
  friction), the 2R and a tree with unaligned revolute and prismatic joints.
* The native observer, detectors' inputs and batch residual against the Python reference
  (``SENSORLESS_NATIVE=0``): equal to 1e-12 N·m.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from sensorless.core import native
from sensorless.core.batch import residual_batch
from sensorless.core.observer import MomentumObserver, run_observer
from sensorless.core.pinocchio_model import JointFriction, PinocchioModel
from sensorless.core.planar2r import Planar2R
from sensorless.offline.robot import load_robot
from sensorless.robots import PLANAR_2R_URDF, example_robot_data_urdf

pytestmark = pytest.mark.skipif(
    native.module() is None, reason=f"native core not built: {native.unavailable_reason()}"
)
ROOT = Path(__file__).resolve().parents[2]
FINGERS = {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}
# 8th-order central difference of a smooth function: weights for ±1..±4 steps
FD8 = np.array([4 / 5, -1 / 5, 4 / 105, -1 / 280])


def panda() -> PinocchioModel:
    return PinocchioModel(example_robot_data_urdf("panda_description/urdf/panda.urdf"), FINGERS)


def ur10e() -> PinocchioModel:
    model = load_robot(ROOT / "examples" / "ur10e" / "robot.toml").build_model()
    assert model.friction is not None  # identified: viscous, Coulomb, offset
    # with a load term, a Stribeck term and a scale as well, the friction model's every part
    model = model.with_friction(
        dataclasses.replace(
            model.friction,
            load=(0.02,) * 6,
            scale=(1.1,) * 6,
            stribeck=(1.0, 2.0, 0.5, 0.3, 0.2, 0.1),
            stribeck_velocity=(0.05, 0.1, 0.1, 0.2, 0.2, 0.3),
        )
    )
    return model.with_payload(
        "wrist_3_link", 2.5, [0.01, -0.02, 0.08], [0.01, 0, 0, 0.012, 0, 0.008]
    )


def tree() -> pin.Model:
    """A tree: an unaligned revolute base, a prismatic (x) and a prismatic (unaligned) branch,
    an RY joint on one branch; random inertias and placements."""
    rng = np.random.default_rng(7)
    model = pin.Model()

    def body(parent: int, joint: object, name: str) -> int:
        placement = pin.SE3(pin.exp3(rng.normal(0, 0.7, 3)), rng.normal(0, 0.3, 3))
        jid = model.addJoint(parent, joint, placement, name)
        inertia = pin.Inertia(
            rng.uniform(0.5, 3.0),
            rng.normal(0, 0.1, 3),
            np.diag(rng.uniform(0.01, 0.05, 3)),
        )
        model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
        return jid

    axis = rng.normal(size=3)
    base = body(0, pin.JointModelRevoluteUnaligned(axis / np.linalg.norm(axis)), "j1")
    a = body(base, pin.JointModelPX(), "j2")
    body(a, pin.JointModelRY(), "j3")
    axis = rng.normal(size=3)
    body(base, pin.JointModelPrismaticUnaligned(axis / np.linalg.norm(axis)), "j4")
    model.armature = np.array([0.1, 0.0, 0.05, 0.2])
    return model


def reference_terms(model: pin.Model, q: np.ndarray, qd: np.ndarray) -> tuple:
    """(p, Cᵀq̇, g) from Pinocchio's matrices: crba, the Coriolis matrix, gravity."""
    data = model.createData()
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    C = pin.computeCoriolisMatrix(model, data, q, qd).copy()
    return M @ qd, C.T @ qd, pin.computeGeneralizedGravity(model, data, q).copy()


def dT_dq(model: pin.Model, q: np.ndarray, qd: np.ndarray, h: float = 0.02) -> np.ndarray:
    """∂T/∂q by 8th-order central differences of Pinocchio's kinetic energy."""
    data = model.createData()
    out = np.zeros(model.nv)
    for i in range(model.nv):
        for k, w in enumerate(FD8, start=1):
            e = np.zeros(model.nv)
            e[i] = k * h
            up = pin.computeKineticEnergy(model, data, q + e, qd)
            down = pin.computeKineticEnergy(model, data, q - e, qd)
            out[i] += w * (up - down) / h
    return out


def ext_dynamics(model: pin.Model):
    ext = native.module()
    assert ext is not None
    return ext.ArmDynamics.from_serialized(model.saveToString())


def arm_2r() -> PinocchioModel:
    return PinocchioModel(PLANAR_2R_URDF)


@pytest.mark.parametrize("name", ["panda", "ur10e", "2r", "tree"])
def test_terms_match_crba_coriolis_gravity_and_dT_dq(name: str) -> None:
    if name == "tree":
        pm, friction = tree(), None
        dyn = ext_dynamics(pm)
    else:
        arm = {"panda": panda, "ur10e": ur10e, "2r": arm_2r}[name]()
        pm, friction = arm.model, arm.friction
        dyn = ext_dynamics(pm)  # rigid body only: friction checked below
    rng = np.random.default_rng(1)
    lo, hi = -2.5, 2.5
    for _ in range(20):
        q = rng.uniform(lo, hi, pm.nv)
        qd = rng.uniform(-3.0, 3.0, pm.nv)
        p, alpha, g = dyn.terms(q, qd)
        p_ref, ctq_ref, g_ref = reference_terms(pm, q, qd)
        scale = 1.0 + np.abs(p_ref).max()
        np.testing.assert_allclose(p, p_ref, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(g, g_ref, rtol=0, atol=1e-12 * (1.0 + np.abs(g_ref).max()))
        ctq = g - alpha  # α = g − Cᵀq̇
        tol = 1e-12 * (1.0 + np.abs(ctq_ref).max())
        np.testing.assert_allclose(ctq, ctq_ref, rtol=0, atol=tol)
    # Cᵀq̇ = ∂T/∂q, by differences of the kinetic energy alone (no Coriolis matrix)
    for _ in range(3):
        q = rng.uniform(lo, hi, pm.nv)
        qd = rng.uniform(-3.0, 3.0, pm.nv)
        p, alpha, g = dyn.terms(q, qd)
        fd = dT_dq(pm, q, qd)
        np.testing.assert_allclose(g - alpha, fd, rtol=0, atol=1e-12 * (1 + np.abs(fd).max()))
    if friction is not None:  # the model's own terms: friction with its load term
        arm_dyn = arm.native()
        q = rng.uniform(lo, hi, pm.nv)
        qd = rng.uniform(-0.05, 0.05, pm.nv)  # inside the smooth sign's band
        p, alpha, g = arm_dyn.terms(q, qd)
        np.testing.assert_allclose(alpha, arm.alpha(q, qd), rtol=0, atol=1e-12 * 100)
        np.testing.assert_allclose(p, arm.M(q) @ qd, rtol=0, atol=1e-12 * 10)


def test_the_pass_on_the_2r_urdf_is_the_papers_closed_form(model: Planar2R) -> None:
    """The O(n) pass on robots/planar_2r.urdf (joint axes −y: Pinocchio's unaligned revolute
    joints) against the closed form of the paper's arm, an independent derivation."""
    dyn = ext_dynamics(arm_2r().model)
    rng = np.random.default_rng(3)
    for _ in range(200):
        q, qd = rng.uniform(-3, 3, 2), rng.uniform(-4, 4, 2)
        p, alpha, g = dyn.terms(q, qd)
        np.testing.assert_allclose(p, model.momentum(q, qd), rtol=0, atol=1e-12)
        np.testing.assert_allclose(alpha, model.alpha(q, qd), rtol=0, atol=1e-12)
        np.testing.assert_allclose(g, model.g(q), rtol=0, atol=1e-12)


def test_planar2r_closed_form_is_the_python_one_bit_for_bit(model: Planar2R) -> None:
    dyn = model.native()
    rng = np.random.default_rng(2)
    for _ in range(2000):
        q, qd = rng.normal(0, 2, 2), rng.normal(0, 3, 2)
        p, alpha, g = dyn.terms(q, qd)
        np.testing.assert_array_equal(p, model.momentum(q, qd))
        np.testing.assert_array_equal(alpha, model.alpha(q, qd))
        np.testing.assert_array_equal(g, model.g(q))


def logs(n: int, N: int = 3000, seed: int = 0) -> tuple[np.ndarray, ...]:
    """A smooth motion with non-uniform sample times and noisy torques."""
    rng = np.random.default_rng(seed)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.5e-3, 1.5e-3, N - 1))])
    w = rng.uniform(0.5, 2.0, n)
    q = 0.8 * np.sin(np.outer(t, w) + rng.uniform(0, 6, n))
    qd = 0.8 * w * np.cos(np.outer(t, w) + rng.uniform(0, 6, n))
    tau = rng.normal(0, 5.0, (N, n))
    return t, q, qd, tau


def python_residual(model, K, t, q, qd, tau, monkeypatch) -> np.ndarray:
    with monkeypatch.context() as mp:
        mp.setenv("SENSORLESS_NATIVE", "0")
        obs = MomentumObserver(model, K)
        obs.reset(t[0], q[0], qd[0])
        assert obs._native is None  # the Python path really ran
        rows = [obs.update(t[k], q[k], qd[k], tau[k - 1]) for k in range(1, len(t))]
        return np.vstack([np.zeros(model.n), *rows])


@pytest.mark.parametrize("name", ["2r", "panda", "ur10e"])
def test_observer_and_batch_equal_the_python_reference(name, model, monkeypatch) -> None:
    arm = model if name == "2r" else panda() if name == "panda" else ur10e()
    K = np.linspace(20.0, 60.0, arm.n)
    t, q, qd, tau = logs(arm.n)
    ref = python_residual(arm, K, t, q, qd, tau, monkeypatch)
    obs = MomentumObserver(arm, K)
    obs.reset(t[0], q[0], qd[0])
    assert obs._native is not None
    online = np.vstack(
        [np.zeros(arm.n), *[obs.update(t[k], q[k], qd[k], tau[k - 1]) for k in range(1, len(t))]]
    )
    np.testing.assert_allclose(online, ref, rtol=0, atol=1e-12)
    assert np.abs(ref).max() > 1.0  # a residual that moved, not zeros on both sides
    # the batch residual is the observer's recursion: bit for bit
    np.testing.assert_array_equal(run_observer(arm, K, t, q, qd, tau), online)
    np.testing.assert_array_equal(residual_batch(arm, K, t, q, qd, tau), online)
    if name != "2r":
        p, alpha, _ = arm.batch_terms(q, qd)
        batch = residual_batch(arm, K, t, q, qd, tau, terms=(p, alpha))
        np.testing.assert_array_equal(batch, online)
    # the state, read back, is the Python one
    state = obs.state
    assert state is not None and state.t == t[-1]
    with monkeypatch.context() as mp:
        mp.setenv("SENSORLESS_NATIVE", "0")
        np.testing.assert_allclose(state.p, arm.momentum(q[-1], qd[-1]), rtol=0, atol=1e-12)
        np.testing.assert_allclose(state.alpha, arm.alpha(q[-1], qd[-1]), rtol=0, atol=1e-12)


def test_a_payload_is_a_new_model_with_its_own_native_terms() -> None:
    """``with_payload`` returns a new model; the original, and its native twin, stay as
    they were (an observer built on it never has to follow it)."""
    arm = panda()
    q, qd = np.full(7, 0.3), np.full(7, 0.5)
    before = arm.native().terms(q, qd)[2]
    loaded = arm.with_payload("panda_link7", 1.5, [0.0, 0.0, 0.1])
    after = loaded.native().terms(q, qd)[2]
    np.testing.assert_allclose(after, loaded.g(q), rtol=0, atol=1e-12 * 100)
    assert np.abs(after - before).max() > 0.5  # 1.5 kg at the flange moves g by newton-metres
    np.testing.assert_array_equal(arm.native().terms(q, qd)[2], before)
    np.testing.assert_array_equal(arm.g(q), before)


def test_inputs_the_fast_path_cannot_take_go_through_the_python_checks(model) -> None:
    obs = MomentumObserver(model, 50.0)
    obs.reset(0.0, [0.1, 0.2], [0.0, 0.0])
    r = obs.update(1e-3, [0.1, 0.2], (0.0, 0.0), np.array([0, 0]))  # lists, ints: converted
    assert r.shape == (2,) and np.all(np.isfinite(r))
    with pytest.raises(ValueError, match=r"q must be finite"):
        obs.update(2e-3, np.array([np.nan, 0.2]), np.zeros(2), np.zeros(2))
    with pytest.raises(ValueError, match=r"sample time must increase"):
        obs.update(1e-3, np.array([0.1, 0.2]), np.zeros(2), np.zeros(2))
    with pytest.raises(ValueError, match=r"qd must have shape \(2,\)"):
        obs.update(2e-3, np.array([0.1, 0.2]), np.zeros(3), np.zeros(2))
    # the rejected samples left the state alone
    assert obs.state is not None and obs.state.t == 1e-3
    fresh = MomentumObserver(model, 50.0)
    with pytest.raises(RuntimeError, match=r"before reset"):
        fresh.update(1e-3, np.zeros(2), np.zeros(2), np.zeros(2))


def test_a_joint_outside_the_native_pass_is_refused_by_name() -> None:
    ext = native.module()
    helical = pin.Model()
    jid = helical.addJoint(0, pin.JointModelHX(0.01), pin.SE3.Identity(), "screw")
    helical.appendBodyToJoint(jid, pin.Inertia.Random(), pin.SE3.Identity())
    with pytest.raises(ValueError, match=r"joint 'screw' .*neither revolute nor prismatic"):
        ext.ArmDynamics.from_serialized(helical.saveToString())
    with pytest.raises(ValueError, match=r"not a serialized Pinocchio model"):
        ext.ArmDynamics.from_serialized("not a model")


def test_native_dynamics_from_urdf_equal_the_python_model() -> None:
    ext = native.module()
    path = example_robot_data_urdf("panda_description/urdf/panda.urdf")
    dyn = ext.ArmDynamics.from_urdf(str(path))
    assert dyn.n == 9 and dyn.joint_names[0] == "panda_joint1"
    full = PinocchioModel(path)
    q, qd = np.linspace(-1, 1, 9), np.linspace(0.5, -0.5, 9)
    p, alpha, g = dyn.terms(q, qd)
    np.testing.assert_allclose(p, full.M(q) @ qd, rtol=0, atol=1e-12)
    np.testing.assert_allclose(alpha, full.alpha(q, qd), rtol=0, atol=1e-11)
    np.testing.assert_allclose(g, full.g(q), rtol=0, atol=1e-11)
    with pytest.raises(ValueError, match=r"URDF"):
        ext.ArmDynamics.from_urdf("/nonexistent.urdf")


def test_friction_is_checked_natively() -> None:
    dyn = panda().native()
    with pytest.raises(ValueError, match=r"friction.viscous must have 7 entries"):
        dyn.set_friction([0.1] * 6, [0.0] * 7, [0.0] * 7, 0.01, [], [])
    with pytest.raises(ValueError, match=r"smooth_velocity must be > 0"):
        dyn.set_friction([0.1] * 7, [0.0] * 7, [0.0] * 7, 0.0, [], [])
    JointFriction((0.1,) * 7, (0.2,) * 7, (0.0,) * 7)  # the Python twin takes the same


@pytest.mark.parametrize("load", [False, True])
@pytest.mark.parametrize("per_joint", [False, True])
def test_two_level_detector_levels_equal_the_python_ones(
    load: bool, per_joint: bool, monkeypatch
) -> None:
    from sensorless.core.thresholds import StateLevels, StateThresholds

    arm = panda()
    th = StateThresholds(
        a=(0.5,) * 7, b=(0.2,) * 7, c=(0.01,) * 7, coulomb=(0.8,) * 7,
        d=(0.03,) * 7 if load else (), hold_samples=7, margin=1.5,
    )  # fmt: skip
    if per_joint:  # each joint its model and margin, and the own-speed term
        th = StateThresholds(
            a=(0.5,) * 7, b=(0.2,) * 6 + (0.0,), c=(0.01,) * 6 + (0.0,), coulomb=(0.8,) * 7,
            d=(0.03,) * 5 + (0.0, 0.0) if load else (), hold_samples=7,
            e=(0.3, 0.1, 0.0, 0.2, 0.4, 0.5, 0.0), margin=2.0,
            models=("state",) * 5 + ("state_no_load", "constant"),
            margins=(1.25, 1.5, 1.75, 2.0, 2.5, 3.0, 1.25),
        )  # fmt: skip
    t, q, qd, _ = logs(7, N=400, seed=5)
    fast = StateLevels(th, arm)
    assert fast._native is not None
    with monkeypatch.context() as mp:
        mp.setenv("SENSORLESS_NATIVE", "0")
        slow = StateLevels(th, arm)
        assert slow._native is None
        ref = np.array([slow.level(t[k], qd[k], q[k]).copy() for k in range(len(t))])
    got = np.array([fast.level(t[k], qd[k], q[k]) for k in range(len(t))])
    np.testing.assert_allclose(got, ref, rtol=1e-13, atol=1e-13)
    assert np.ptp(ref[:, 0]) > 0.1  # the levels move with the state
    # a fault leaves the state alone; reset forgets the hold
    from sensorless.core.faults import SensorFault

    with pytest.raises(SensorFault):
        fast.level(t[-1], qd[-1], q[-1])  # same time again
    fast.reset()
    np.testing.assert_allclose(fast.level(0.0, qd[0], q[0]), ref[0], rtol=1e-13, atol=1e-13)


def test_isolation_is_eq_8() -> None:
    from sensorless.core.detection import isolate_link

    ext = native.module()
    rng = np.random.default_rng(9)
    for _ in range(200):
        r, level = rng.normal(0, 1, 6), rng.uniform(0.2, 1.5, 6)
        assert ext.isolate_link(r, level) == isolate_link(r, level)


def test_one_model_serves_threads_without_mixing_their_samples() -> None:
    import threading

    arm = panda()
    t, q, qd, tau = logs(7, N=4000, seed=11)
    ref_terms = arm.batch_terms(q, qd)
    ref_r = run_observer(arm, 30.0, t, q, qd, tau)
    errors: list[float] = []

    def work() -> None:
        for _ in range(3):
            terms = arm.batch_terms(q, qd)
            r = run_observer(arm, 30.0, t, q, qd, tau)
            worst = max(np.abs(x - y).max() for x, y in zip(terms, ref_terms, strict=True))
            errors.append(max(worst, np.abs(r - ref_r).max()))

    threads = [threading.Thread(target=work) for _ in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert len(errors) == 12 and max(errors) == 0.0


def test_models_observers_and_detectors_copy_and_pickle_after_native_use(model) -> None:
    import copy
    import pickle

    from sensorless.core.thresholds import StateLevels, StateThresholds

    arm = panda()
    for m in (model, arm):
        assert m.native() is not None
        clone = pickle.loads(pickle.dumps(m))
        q, qd = np.full(m.n, 0.2), np.full(m.n, 0.4)
        np.testing.assert_array_equal(clone.native().terms(q, qd)[0], m.native().terms(q, qd)[0])
    t, q, qd, tau = logs(7, N=400, seed=12)
    obs = MomentumObserver(arm, 40.0)
    obs.reset(t[0], q[0], qd[0])
    for k in range(1, 200):
        obs.update(t[k], q[k], qd[k], tau[k - 1])
    twin = copy.deepcopy(obs)  # mid-run: goes on from the same state
    assert twin._native is None
    for k in range(200, 400):
        np.testing.assert_allclose(
            twin.update(t[k], q[k], qd[k], tau[k - 1]),
            obs.update(t[k], q[k], qd[k], tau[k - 1]),
            rtol=0, atol=1e-12,
        )  # fmt: skip
    th = StateThresholds(a=(0.5,) * 7, b=(0.2,) * 7, c=(0.01,) * 7, coulomb=(0.8,) * 7)
    det = StateLevels(th)
    det.level(0.0, qd[0])
    again = pickle.loads(pickle.dumps(det))
    assert again._native is None
    again.reset()
    assert again._native is not None  # reset() gives the copy its native twin back
    fresh = StateLevels(th)
    np.testing.assert_array_equal(again.level(0.0, qd[3]), fresh.level(0.0, qd[3]))


def test_an_observer_on_a_loaded_model_equals_the_python_reference(monkeypatch) -> None:
    """The model with a payload (a new model) runs its own observer and detector, native and
    Python alike; the unloaded model's levels differ by the payload's load term."""
    from sensorless.core.thresholds import StateLevels, StateThresholds

    th = StateThresholds(
        a=(0.5,) * 7, b=(0.2,) * 7, c=(0.01,) * 7, coulomb=(0.8,) * 7, d=(0.05,) * 7
    )
    t, q, qd, tau = logs(7, N=300, seed=13)

    def run(payload: bool) -> tuple[np.ndarray, np.ndarray]:
        arm = panda()
        if payload:
            arm = arm.with_payload("panda_link7", 3.0, [0.0, 0.0, 0.1])
        obs, det = MomentumObserver(arm, 40.0), StateLevels(th, arm)
        obs.reset(t[0], q[0], qd[0])
        det.level(t[0], qd[0], q[0])
        rs, levels = [], []
        for k in range(1, len(t)):
            rs.append(obs.update(t[k], q[k], qd[k], tau[k - 1]))
            levels.append(det.level(t[k], qd[k], q[k]).copy())
        return np.array(rs), np.array(levels)

    r_native, lv_native = run(True)
    with monkeypatch.context() as mp:
        mp.setenv("SENSORLESS_NATIVE", "0")
        r_ref, lv_ref = run(True)
    np.testing.assert_allclose(r_native, r_ref, rtol=0, atol=1e-11)
    np.testing.assert_allclose(lv_native, lv_ref, rtol=1e-13, atol=1e-13)
    _, lv_bare = run(False)
    assert np.abs(lv_ref[-1] - lv_bare[-1]).max() > 0.05  # the payload's load term


def test_a_detector_without_load_term_ignores_q_as_the_python_one_does() -> None:
    from sensorless.core.thresholds import StateLevels, StateThresholds

    det = StateLevels(StateThresholds(a=(0.5,) * 2, b=(0.2,) * 2, c=(0.0,) * 2,
                                           coulomb=(0.1,) * 2))  # fmt: skip
    assert det._native is not None
    det.step(0.0, np.zeros(2), np.zeros(5))  # q is not read without a load term
