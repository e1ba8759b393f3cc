"""The C++ API without Python: the example loop (native/examples/observer_loop) is configured
with ``find_package(sensorless)`` against the installed package, built, and run over a log;
its residual is the Python API's (bit for bit: one library) and the Python reference's."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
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
pytestmark = [
    pytest.mark.skipif(
        native.module() is None, reason=f"native core not built: {native.unavailable_reason()}"
    ),
    pytest.mark.xdist_group("cpp_api"),  # the example is built once, on one worker
]


def cmake(*args: str) -> None:
    exe = shutil.which("cmake")
    assert exe is not None, "cmake is needed to build the C++ code"
    proc = subprocess.run([exe, *args], capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]


def build_example(build: Path, sensorless_dir: str) -> Path:
    cmake("-S", str(EXAMPLE), "-B", str(build), f"-Dsensorless_DIR={sensorless_dir}")
    cmake("--build", str(build))
    return build / "observer_loop"


@pytest.fixture(scope="module")
def example(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The example built against the package pip installed (site-packages/sensorless)."""
    return build_example(tmp_path_factory.mktemp("observer_loop"), native.cmake_dir())


def write_log(path: Path, t, q, qd, tau) -> None:
    n = q.shape[1]
    header = ["t"] + [f"{s}_{i}" for s in ("q", "qd", "tau") for i in range(1, n + 1)]
    np.savetxt(path, np.column_stack([t, q, qd, tau]), delimiter=",", fmt="%.17g",
               header=",".join(header), comments="")  # fmt: skip


def test_example_loop_gives_the_python_residual(example: Path, tmp_path: Path, monkeypatch):
    urdf = example_robot_data_urdf("panda_description/urdf/panda.urdf")
    arm = PinocchioModel(urdf, FINGERS, armature=np.full(7, 0.05))  # in the serialized model
    arm = arm.with_payload("panda_link7", 0.8, [0.0, 0.02, 0.12])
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


def test_a_plain_cmake_build_installs_a_package_the_example_finds(tmp_path: Path) -> None:
    """Without pip: the repository's CMakeLists builds and installs the C++ library alone
    (headers, libsensorless, CMake package under a prefix), and the example runs on it.
    About 80 s: the library is compiled from nothing, as a C++ user would (Pinocchio's
    templates are instantiated in it)."""
    cmeel = subprocess.run(
        [sys.executable, "-m", "cmeel", "cmake"], check=True, capture_output=True, text=True
    ).stdout.strip()
    prefix = tmp_path / "prefix"
    # the documented command: no Python needed once CMEEL_PREFIX is given
    cmake("-S", str(ROOT), "-B", str(tmp_path / "lib"), f"-DCMEEL_PREFIX={cmeel}",
          f"-DCMAKE_INSTALL_PREFIX={prefix}")  # fmt: skip
    cmake("--build", str(tmp_path / "lib"), "-j", "2")
    cmake("--install", str(tmp_path / "lib"))
    assert (prefix / "include" / "sensorless" / "sensorless.hpp").is_file()
    exe = build_example(tmp_path / "example", str(prefix / "lib" / "cmake" / "sensorless"))
    urdf = example_robot_data_urdf("panda_description/urdf/panda.urdf")
    t = np.arange(50) * 1e-3
    z = np.zeros((50, 9))
    write_log(tmp_path / "log.csv", t, z, z, z)  # at rest, no torque: r = −g filtered
    proc = subprocess.run(
        [str(exe), str(urdf), str(tmp_path / "log.csv"), str(tmp_path / "r.csv")],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    r = np.loadtxt(tmp_path / "r.csv", delimiter=",", skiprows=1)[:, 1:]
    g = PinocchioModel(urdf).g(np.zeros(9))
    # at rest with τ = 0: τ_c = g(q) (the contact must hold the arm), r → (1 − e^{−50 t}) g
    np.testing.assert_allclose(r[-1], (1 - np.exp(-50 * t[-1])) * g, rtol=1e-12, atol=1e-12)
