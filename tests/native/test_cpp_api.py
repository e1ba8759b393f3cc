"""The C++ API without Python: the example loop (native/examples/observer_loop) is configured
with ``find_package(sensorless)`` against the installed package, built, and run over a log;
its residual is the Python API's (bit for bit: one library) and the Python reference's."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from sensorless.core import native
from sensorless.core.observer import MomentumObserver
from sensorless.core.pinocchio_model import PinocchioModel
from sensorless.robots import example_robot_data_urdf

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "native" / "examples" / "observer_loop"
FINGERS = {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}
pytestmark = pytest.mark.skipif(
    native.module() is None, reason=f"native core not built: {native.unavailable_reason()}"
)


@pytest.fixture(scope="module")
def example(tmp_path_factory: pytest.TempPathFactory) -> Path:
    cmake = shutil.which("cmake")
    assert cmake is not None, "cmake is needed to build the C++ example"
    build = tmp_path_factory.mktemp("observer_loop")
    subprocess.run(
        [cmake, "-S", str(EXAMPLE), "-B", str(build), f"-Dsensorless_DIR={native.cmake_dir()}"],
        check=True, capture_output=True, text=True,
    )  # fmt: skip
    subprocess.run([cmake, "--build", str(build)], check=True, capture_output=True, text=True)
    return build / "observer_loop"


def write_log(path: Path, t, q, qd, tau) -> None:
    n = q.shape[1]
    header = ["t"] + [f"{s}_{i}" for s in ("q", "qd", "tau") for i in range(1, n + 1)]
    np.savetxt(path, np.column_stack([t, q, qd, tau]), delimiter=",", fmt="%.17g",
               header=",".join(header), comments="")  # fmt: skip


def test_example_loop_gives_the_python_residual(example: Path, tmp_path: Path, monkeypatch):
    arm = PinocchioModel(example_robot_data_urdf("panda_description/urdf/panda.urdf"), FINGERS)
    arm.add_payload("panda_link7", 0.8, [0.0, 0.02, 0.12])
    arm.model.armature = np.full(7, 0.05)  # before native(): carried by the serialized model
    model_file = tmp_path / "panda.txt"
    model_file.write_text(arm.model.saveToString())
    rng = np.random.default_rng(4)
    N = 2000
    t = np.arange(N) * 1e-3
    w = rng.uniform(0.5, 2.0, 7)
    q = 0.7 * np.sin(np.outer(t, w))
    qd = 0.7 * w * np.cos(np.outer(t, w))
    tau = rng.normal(0.0, 3.0, (N, 7))
    write_log(tmp_path / "log.csv", t, q, qd, tau)
    out = tmp_path / "r.csv"
    proc = subprocess.run(
        [str(example), str(model_file), str(tmp_path / "log.csv"), str(out), "40"],
        check=True, capture_output=True, text=True,
    )  # fmt: skip
    timing = json.loads(proc.stdout)
    assert timing["samples"] == N and timing["joints"] == 7
    assert 0 < timing["update_us_median"] <= timing["update_us_max"]
    r_cpp = np.loadtxt(out, delimiter=",", skiprows=1)[:, 1:]

    obs = MomentumObserver(arm, 40.0)
    obs.reset(t[0], q[0], qd[0])
    rows = [obs.update(t[k], q[k], qd[k], tau[k - 1]) for k in range(1, N)]
    r_py = np.vstack([np.zeros(7), *rows])
    np.testing.assert_array_equal(r_cpp, r_py)  # one library, one arithmetic
    monkeypatch.setenv("SENSORLESS_NATIVE", "0")
    ref = MomentumObserver(arm, 40.0)
    ref.reset(t[0], q[0], qd[0])
    rows = [ref.update(t[k], q[k], qd[k], tau[k - 1]) for k in range(1, N)]
    np.testing.assert_allclose(r_cpp, np.vstack([np.zeros(7), *rows]), rtol=0, atol=1e-12)
    assert np.abs(r_cpp).max() > 1.0  # the torques are not the model's: r moves


def test_example_loop_names_a_bad_log(example: Path, tmp_path: Path) -> None:
    (tmp_path / "log.csv").write_text("t,q\n0.0,0.1\n")
    proc = subprocess.run(
        [str(example), str(example_robot_data_urdf("panda_description/urdf/panda.urdf")),
         str(tmp_path / "log.csv"), str(tmp_path / "r.csv")],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert proc.returncode == 2
    assert "each log row needs 1 + 3·9 columns" in proc.stderr
