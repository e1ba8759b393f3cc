"""`sensorless identify` on the real UR10e's exciting trajectories: a robot file that the
other commands read, and a model that predicts logs it never saw better than the published
identification (UR10E_parameters.txt, examples/ur10e/robot.toml)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sensorless.offline.robot import load_robot

ROOT = Path(__file__).resolve().parents[2]
ROBOT = ROOT / "examples" / "ur10e" / "robot.toml"
DATA = ROOT.parent / "shared" / "data" / "ur10e"
FIT = ["moving_20_02_05-20sec_12harm.csv", "moving_20_02_06-20sec_10harm.csv",
       "moving_20_02_12-50sec_12harm.csv", "moving_20_02_05-20sec_8harm.csv"]  # fmt: skip
HOLDOUT = ["moving_20_02_10-30sec_12harm.csv", "moving_20_02_12-40sec_12harm.csv"]

pytestmark = pytest.mark.skipif(not DATA.is_dir(), reason=f"no UR10e logs at {DATA}")


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sensorless", *args], capture_output=True,
                          text=True, check=False)  # fmt: skip


@pytest.fixture(scope="module")
def identified(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("identify") / "ur10e"
    proc = cli("identify", "--robot", str(ROBOT), *(str(DATA / f) for f in FIT),
               "--holdout", *(str(DATA / f) for f in HOLDOUT), "--out", str(out))  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "do not excite" in proc.stderr  # joint 1's vertical axis: link 1's mass, etc.
    return out


def test_the_identified_model_predicts_unseen_logs_better_than_the_published_one(identified):
    summary = json.loads((identified / "summary.json").read_text())
    assert [h["file"] for h in summary["holdout"]] == HOLDOUT
    for h in summary["holdout"]:
        mine, published = np.array(h["rms_nm"]), np.array(h["rms_nm_input_model"])
        assert np.all(mine[:5] < published[:5]), h  # joints 1-5, on every log left out
        assert mine.sum() < published.sum()
    assert 1.0 < summary["condition"] < 100.0  # columns scaled: exciting trajectories
    assert (identified / "holdout.png").stat().st_size > 20_000  # the first log left out


def test_the_robot_file_written_is_one_the_other_commands_read(identified, tmp_path):
    cfg = load_robot(identified / "robot.toml")
    assert cfg.urdf == load_robot(ROBOT).urdf  # its URDF path resolves from where it is
    model = cfg.build_model()
    assert model.n == 6 and model.friction is not None
    assert np.all(np.asarray(model.model.armature) >= 0)
    proc = cli("calibrate", "--robot", str(identified / "robot.toml"),
               str(DATA / "static_pose_p1.csv"), str(DATA / HOLDOUT[0]),
               "--out", str(tmp_path / "th.toml"))  # fmt: skip
    assert proc.returncode == 0, proc.stderr


def test_a_log_too_short_and_a_payload_robot_are_refused(tmp_path) -> None:
    short = tmp_path / "short.csv"
    short.write_text("".join((DATA / FIT[0]).read_text().splitlines(keepends=True)[:60]))
    proc = cli("identify", "--robot", str(ROBOT), str(short), "--out", str(tmp_path / "o"))
    assert proc.returncode == 2 and "identification needs more than" in proc.stderr
    assert not (tmp_path / "o").exists()
    robot = tmp_path / "robot.toml"
    urdf = ROBOT.parent / "data" / "ur10e.urdf"
    text = ROBOT.read_text().replace('urdf = "data/ur10e.urdf"', f'urdf = "{urdf}"')
    robot.write_text(
        text + '\n[[payloads]]\nlink = "wrist_3_link"\nmass = 2.0\ncom = [0, 0, 0.05]\n'
    )
    proc = cli("identify", "--robot", str(robot), str(DATA / FIT[0]), "--out", str(tmp_path / "p"))
    assert proc.returncode == 2 and "payloads: identify the arm from logs without" in proc.stderr


def test_logs_without_motion_say_what_to_record(tmp_path) -> None:
    proc = cli("identify", "--robot", str(ROBOT), str(DATA / "static_pose_p1.csv"),
               str(DATA / "static_pose_p2.csv"), "--out", str(tmp_path / "o"))  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    assert "the logs do not excite joint 1: armature (and 14 more" in proc.stderr
    assert "record motions where every joint moves both ways" in proc.stderr
    assert not (tmp_path / "o").exists()


def test_a_payload_log_without_its_mass_is_refused(tmp_path) -> None:
    meta = tmp_path / "meta.csv"
    meta.write_text(f"file,day,motion,payload_kg\n{FIT[0]},d1,fourier,\n"
                    "payload_2805g_20_02_19_14harm50sec.csv,d1,payload,\n")  # fmt: skip
    proc = cli("identify", "--robot", str(ROBOT), str(DATA / FIT[0]),
               str(DATA / "payload_2805g_20_02_19_14harm50sec.csv"), "--meta", str(meta),
               "--out", str(tmp_path / "o"))  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    assert "row 3: payload_2805g_20_02_19_14harm50sec.csv is a payload log" in proc.stderr
    assert "without its mass: give payload_kg" in proc.stderr
    assert not (tmp_path / "o").exists()
