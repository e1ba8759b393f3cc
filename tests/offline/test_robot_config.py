"""Robot TOML: identified standard parameters → Pinocchio inertias, paths, errors."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from sensorless.config import ConfigError
from sensorless.core.pinocchio_model import inertia_from_standard
from sensorless.offline.robot import load_robot

ROBOT = Path(__file__).resolve().parents[2] / "examples" / "ur10e" / "robot.toml"


def test_standard_parameters_convert_by_the_parallel_axis_theorem() -> None:
    # reference: I_origin = I_c + m (‖c‖² 1 − c cᵀ), written out here by hand
    rng = np.random.default_rng(3)
    m, c = 2.5, np.array([0.1, -0.05, 0.3])
    a, b, h = 0.2, 0.1, 0.4  # a solid box a × b × h [m], turned by a random rotation R
    R, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    I_c = R @ np.diag(m / 12 * np.array([b * b + h * h, a * a + h * h, a * a + b * b])) @ R.T
    I_o = I_c + m * (c @ c * np.eye(3) - np.outer(c, c))
    std = [I_o[0, 0], I_o[0, 1], I_o[0, 2], I_o[1, 1], I_o[1, 2], I_o[2, 2], *(m * c), m]
    inertia = inertia_from_standard(std)
    assert inertia.mass == pytest.approx(m)
    np.testing.assert_allclose(inertia.lever, c, atol=1e-14)
    np.testing.assert_allclose(inertia.inertia, I_c, atol=1e-12)
    with pytest.raises(ValueError, match="mass must be > 0"):
        inertia_from_standard([1, 0, 0, 1, 0, 1, 0, 0, 0, 0.0])


@pytest.mark.parametrize(
    ("moments", "message"),
    [
        ((-0.01, 0.02, 0.02), "negative principal moment"),
        ((0.01, 0.01, 0.05), "break the triangle inequality I1 \\+ I2 >= I3"),
    ],
)
def test_unphysical_link_inertias_are_refused(moments, message) -> None:
    # about the centre of mass at the origin (c = 0), so the standard parameters are I_c
    Ixx, Iyy, Izz = moments
    with pytest.raises(ValueError, match=message):
        inertia_from_standard([Ixx, 0, 0, Iyy, 0, Izz, 0, 0, 0, 1.0])


def test_ur10e_model_uses_the_identified_links() -> None:
    cfg = load_robot(ROBOT)
    assert cfg.urdf == (ROBOT.parent / "data" / "ur10e.urdf").resolve()  # relative to the TOML
    ident, urdf = cfg.build_model(), cfg.build_model(identified=False)
    assert ident.n == urdf.n == 6
    link2 = cfg.spec.links[1].standard
    assert ident.model.inertias[2].mass == pytest.approx(link2[9])
    np.testing.assert_allclose(ident.model.inertias[2].lever, np.array(link2[6:9]) / link2[9])
    assert urdf.model.inertias[2].mass == pytest.approx(12.93)  # the URDF's upper arm
    q = np.array([0.1, -1.2, 1.0, -0.5, 1.2, 0.3])
    # armature (rotor inertia): the identified model minus the same model without it is
    # exactly diag(armature) (a reflected rotor inertia adds to M_ii and nowhere else)
    no_armature = dataclasses.replace(cfg, spec=dataclasses.replace(cfg.spec, armature=()))
    diff = ident.M(q) - no_armature.build_model().M(q)
    np.testing.assert_allclose(diff, np.diag(cfg.spec.armature), atol=1e-12)
    assert cfg.spec.armature[1] == pytest.approx(3.7434)  # robot.toml: the shoulder's rotor
    assert ident.M(q)[1, 1] - urdf.M(q)[1, 1] != pytest.approx(0.0)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (("drive_gains = [10.0,", "drive_gains = [0.0,"), r"robot\.drive_gains must be nonzero"),
        (
            ('joint = "elbow_joint"', 'joint = "knee_joint"'),
            "'knee_joint' is not an unlocked joint",
        ),
        (("[observer]", "[observers]"), "unknown key observers"),
        (("columns = 31", "columns = 12"), r"log\.qd: column 13 is outside 1\.\.12"),
        (('urdf = "data/ur10e.urdf"', 'urdf = "nowhere.urdf"'), r"robot\.urdf: no file"),
    ],
)
def test_bad_robot_files_name_the_key(tmp_path: Path, edit, message: str) -> None:
    text = ROBOT.read_text(encoding="utf-8")
    assert edit[0] in text
    bad = tmp_path / "robot.toml"
    (tmp_path / "data").symlink_to(ROBOT.parent / "data")
    bad.write_text(text.replace(edit[0], edit[1], 1), encoding="utf-8")
    with pytest.raises(ConfigError, match=message):
        load_robot(bad).build_model()


def _variant(tmp_path: Path, edits: list[tuple[str, str]], log_edit=None) -> Path:
    text = ROBOT.read_text().replace(
        'urdf = "data/ur10e.urdf"', f'urdf = "{ROBOT.parent}/data/ur10e.urdf"'
    )
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new, 1)
    path = tmp_path / "robot.toml"
    path.write_text(text)
    return path


def test_a_negative_drive_gain_reads_a_current_of_the_opposite_sign(tmp_path: Path) -> None:
    from sensorless.offline.signals import signals

    log = ROBOT.parent / "data" / "static_pose_p2.csv"
    lines = []
    for line in log.read_text().splitlines():
        cells = line.split(",")
        cells[14] = repr(-float(cells[14]))  # joint 2's current, column 15, negated
        lines.append(",".join(cells))
    flipped = tmp_path / "flipped.csv"
    flipped.write_text("\n".join(lines) + "\n")
    cfg = load_robot(ROBOT)
    neg = load_robot(_variant(tmp_path, [("10.6956", "-10.6956")]))
    a = signals(cfg, cfg.build_model(), log)
    b = signals(neg, neg.build_model(), flipped)
    np.testing.assert_allclose(b.tau, a.tau, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.r, a.r, rtol=0, atol=1e-9)


def test_without_observer_gains_the_rule_of_the_sample_rate_applies(tmp_path: Path) -> None:
    from sensorless.offline.signals import signals

    cfg = load_robot(ROBOT)  # K = 10/s, stated for the 10 ms period
    rule = load_robot(
        _variant(tmp_path, [("[observer]\nK = [10.0, 10.0, 10.0, 10.0, 10.0, 10.0]", "")])
    )
    log = ROBOT.parent / "data" / "moving_20_02_05-20sec_12harm.csv"
    a, b = signals(cfg, cfg.build_model(), log), signals(rule, rule.build_model(), log)
    steps = np.diff(a.t)
    np.testing.assert_allclose(b.K, 1.0 / (10 * np.median(steps)))
    assert np.median(steps) == pytest.approx(0.01, abs=1e-9)  # so the rule gives the stated K
    np.testing.assert_allclose(b.r, a.r, atol=1e-6)


def test_load_dependent_friction_and_scale() -> None:
    from sensorless.core.pinocchio_model import JointFriction

    f = JointFriction((1.0, 2.0), (3.0, 4.0), (0.5, -0.5), 0.01, load=(0.1, 0.0), scale=(2.0, 1.0))
    qd, g = np.array([10.0, -10.0]), np.array([-50.0, 80.0])  # tanh(±1000) = ±1
    # by hand: s (F_v q̇ + (F_c + F_l |g|) sign(q̇) + τ_0)
    expected = np.array([2.0 * (10.0 + (3.0 + 5.0) + 0.5), 1.0 * (-20.0 - 4.0 - 0.5)])
    np.testing.assert_allclose(f.torque(qd, g), expected)
    assert f.load_dependent
    with pytest.raises(ValueError, match="needs g"):
        f.torque(qd)
    with pytest.raises(ValueError, match="scale must be > 0"):
        JointFriction((1.0,), (1.0,), (0.0,), scale=(0.0,))


def test_a_payload_adds_its_gravity_torque(tmp_path: Path) -> None:
    # 5 kg at 0.1 m along tool0's z (the flange normal): the gravity torque grows by
    # J_pᵀ (m g) at that point — Pinocchio's frame Jacobian as the independent reference
    import pinocchio as pin

    base = load_robot(ROBOT).build_model()
    path = tmp_path / "robot.toml"
    path.write_text(
        ROBOT.read_text().replace(
            'urdf = "data/ur10e.urdf"', f'urdf = "{ROBOT.parent}/data/ur10e.urdf"'
        )
        + '\n[[payloads]]\nlink = "tool0"\nmass = 5.0\ncom = [0.0, 0.0, 0.1]\n'
    )
    loaded = load_robot(path).build_model()
    q = np.array([0.3, -1.1, 1.2, -0.4, 0.9, 0.2])
    m = pin.Model(base.model)
    fid = m.getFrameId("tool0")
    tool = m.frames[fid]
    at_com = tool.placement * pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.1]))
    pid = m.addFrame(pin.Frame("com", tool.parentJoint, fid, at_com, pin.FrameType.OP_FRAME))
    d = m.createData()
    J = pin.computeFrameJacobian(m, d, q, pid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
    extra = -J.T @ (5.0 * np.array([0.0, 0.0, -9.81]))
    np.testing.assert_allclose(loaded.g(q) - base.g(q), extra, atol=1e-9)
    with pytest.raises(ValueError, match="fixed to the base"):
        base.with_payload("base_link", 1.0, (0.0, 0.0, 0.0))
