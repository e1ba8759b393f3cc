"""Physically consistent identification: the log-Cholesky map against independent checks of
a body's physics, and a fit that recovers known parameters from synthetic samples."""

from __future__ import annotations

import numpy as np
import pytest

from sensorless.core.model_id import (
    identify,
    log_cholesky_from_standard,
    pseudo_inertia,
    regressor,
    standard_and_jacobian,
    standard_from_log_cholesky,
)
from sensorless.core.pinocchio_model import PinocchioModel
from sensorless.robots import example_robot_data_urdf

UR5 = "ur_description/urdf/ur5_robot.urdf"


def physical(pi: np.ndarray) -> bool:
    """A body some positive density has: m > 0, and the inertia about the centre of mass
    positive definite with each principal moment at most the sum of the other two."""
    m, h = pi[0], pi[1:4]
    if not m > 0:
        return False
    ixx, ixy, iyy, ixz, iyz, izz = pi[4:]
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    c = h / m
    about_com = inertia - m * (np.dot(c, c) * np.eye(3) - np.outer(c, c))  # parallel axes
    e = np.linalg.eigvalsh(about_com)
    return bool(e[0] > 0 and e[2] <= e[0] + e[1] + 1e-12 * e[2])


def test_every_log_cholesky_point_is_a_body_and_the_map_inverts() -> None:
    rng = np.random.default_rng(0)
    for _ in range(500):
        theta = rng.normal(0.0, 1.0, 10)
        pi = standard_from_log_cholesky(theta)
        assert physical(pi)
        np.testing.assert_allclose(log_cholesky_from_standard(pi), theta, atol=1e-9)
    arm = PinocchioModel(example_robot_data_urdf(UR5))
    for j in range(1, arm.n + 1):
        pi = arm.model.inertias[j].toDynamicParameters()
        back = standard_from_log_cholesky(log_cholesky_from_standard(pi))
        np.testing.assert_allclose(back, pi, rtol=1e-9, atol=1e-12)
    # the fit's Jacobian: against central differences of the map
    theta = rng.normal(0.0, 1.0, (3, 10))
    _, jac = standard_and_jacobian(theta)
    for k in range(10):
        step = np.zeros(10)
        step[k] = 1e-6
        diff = standard_and_jacobian(theta + step)[0] - standard_and_jacobian(theta - step)[0]
        np.testing.assert_allclose(jac[:, :, k], diff / 2e-6, atol=1e-7)
    not_a_body = np.array([1.0, 0, 0, 0, 1.0, 0, 1.0, 0, 0, 3.0])  # I_zz > I_xx + I_yy
    assert not physical(not_a_body)
    assert np.linalg.eigvalsh(pseudo_inertia(not_a_body))[0] < 0
    with pytest.raises(ValueError, match="no body"):
        log_cholesky_from_standard(not_a_body)


def _samples(rng: np.random.Generator, N: int, n: int) -> tuple[np.ndarray, ...]:
    return (rng.uniform(-np.pi, np.pi, (N, n)), rng.uniform(-1.5, 1.5, (N, n)),
            rng.uniform(-3.0, 3.0, (N, n)))  # fmt: skip


def test_identify_recovers_a_known_arm_from_noisy_samples() -> None:
    arm = PinocchioModel(example_robot_data_urdf(UR5))
    n, rng = arm.n, np.random.default_rng(1)
    # the true arm: the URDF's bodies moved in log-Cholesky space (still bodies), with rotor
    # inertias and friction the URDF does not have
    start = [arm.model.inertias[j].toDynamicParameters() for j in range(1, n + 1)]
    true = np.array([standard_from_log_cholesky(log_cholesky_from_standard(p)
                     + rng.normal(0.0, 0.15, 10)) for p in start])  # fmt: skip
    armature = rng.uniform(0.05, 0.3, n)
    viscous, coulomb, offset = rng.uniform(0.5, 3, n), rng.uniform(0.5, 2, n), rng.normal(0, 0.3, n)
    v_s = 0.01

    def torque(q, qd, qdd):
        tau = np.einsum("kij,j->ki", regressor(arm, q, qd, qdd), true.ravel()) + qdd * armature
        return tau + viscous * qd + coulomb * np.tanh(qd / v_s) + offset

    q, qd, qdd = _samples(rng, 1500, n)
    noise = 0.05  # N·m
    tau = torque(q, qd, qdd) + rng.normal(0.0, noise, q.shape)
    est = identify(arm, q, qd, qdd, tau, smooth_velocity=v_s)
    assert all(physical(p) for p in est.standard)  # never a body that cannot exist
    # ordinary least squares on the same samples (friction and rotor inertias given): the
    # minimum-norm answer in the directions the samples do not excite has impossible bodies
    Y = regressor(arm, q, qd, qdd).reshape(-1, 10 * n)
    known = qdd * armature + viscous * qd + coulomb * np.tanh(qd / v_s) + offset
    ols, *_ = np.linalg.lstsq(Y, (tau - known).ravel(), rcond=None)
    assert not all(physical(p) for p in ols.reshape(n, 10))
    # held out: new samples, predicted to the noise; the URDF alone is far off
    hq, hqd, hqdd = _samples(rng, 500, n)
    truth = torque(hq, hqd, hqdd)
    err = est.predict(arm, hq, hqd, hqdd) - truth
    # to the noise, but for the prior's pull where the samples leave directions free (it
    # holds them near the URDF's, a little off the truth's; 10 % of the noise at most here)
    assert np.sqrt(np.mean(err**2, axis=0)).max() < 1.25 * noise
    urdf = np.einsum("kij,j->ki", regressor(arm, hq, hqd, hqdd), np.concatenate(start)) - truth
    assert np.sqrt(np.mean(urdf**2, axis=0)).min() > 10 * noise
    # friction has columns of its own: recovered within 5 %
    np.testing.assert_allclose(est.viscous, viscous, rtol=0.05)
    np.testing.assert_allclose(est.coulomb, coulomb, rtol=0.05)
    np.testing.assert_allclose(est.offset, offset, atol=0.05 * np.abs(offset).max())
    # joint 1's axis is vertical: gravity and the first body's mass never act on it
    assert "joint 1: m" in est.unexcited
    # samples drawn over the whole state space excite every base direction evenly: the
    # scaled regressor's excited part is well conditioned (7.4 here; identify refuses > 1e5)
    assert 1.0 < est.condition < 50.0
    assert np.all(est.rms_nm < 1.2 * noise)


def test_identify_refuses_too_few_samples() -> None:
    arm = PinocchioModel(example_robot_data_urdf(UR5))
    q, qd, qdd = _samples(np.random.default_rng(2), 5, arm.n)
    with pytest.raises(ValueError, match="5 samples cannot fix 84 parameters"):
        identify(arm, q, qd, qdd, np.zeros_like(q))
