"""`sensorless study`: seeded independent runs, a row per run (errors included), resumable
after a kill with no duplicate or lost row, every bad study file refused by key."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from sensorless.config import ConfigError
from sensorless.study import execute, load_study

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "scenarios" / "panda" / "panda_link7.toml"


def write(tmp: Path, body: str, runs: int = 3) -> Path:
    path = tmp / "study.toml"
    path.write_text(
        f'[study]\nname = "t"\nbase = "{BASE}"\nseed = 4\nruns = {runs}\n' + body, encoding="utf-8"
    )
    return path


GRID = '[grid]\n"free_motion.on_collision" = ["stop2", "torque_reflex"]\n'
RANDOM = '[random]\n"obstacles.0.stiffness" = { dist = "loguniform", low = 1e3, high = 7.5e4 }\n'


def table(out: Path) -> list[dict]:
    rows = pq.read_table(out / "results.parquet").to_pylist()
    for row in rows:
        row.pop("wall_s")
    return rows


def test_runs_are_seeded_by_index_alone_and_rows_hold_params_and_summary(tmp_path) -> None:
    study = load_study(write(tmp_path, GRID + RANDOM))
    assert study.size == 6
    again = load_study(write(tmp_path, GRID + RANDOM))
    assert [study.parameters(i) for i in range(6)] == [again.parameters(i) for i in range(6)]
    assert len({study.parameters(i)["obstacles.0.stiffness"] for i in range(6)}) == 6
    one, two = tmp_path / "one", tmp_path / "two"
    execute(study, one, workers=1, progress=False)
    execute(study, two, workers=2, progress=False)
    rows = table(one)
    assert rows == table(two)  # the same rows whatever the number of workers
    assert [r["run"] for r in rows] == list(range(6))
    assert all(r["error"] is None and r["detection_s"] is not None for r in rows)
    reflex = [r["clamp_force_n"] for r in rows if r["param.free_motion.on_collision"] != "stop2"]
    stop = [r["clamp_force_n"] for r in rows if r["param.free_motion.on_collision"] == "stop2"]
    assert max(reflex) < min(stop)  # what the study is for: the rows carry the physics


def test_a_failed_run_is_a_row_with_its_error(tmp_path) -> None:
    body = '[grid]\n"simulation.duration" = [2.0, 1.5004]\n'
    out = tmp_path / "out"
    execute(load_study(write(tmp_path, body)), out, workers=1, progress=False)
    ok, bad = table(out)
    assert ok["error"] is None
    assert "whole number of control_period" in bad["error"]


def test_a_killed_study_resumes_with_no_duplicate_or_lost_row(tmp_path) -> None:
    study_file = write(tmp_path, GRID + RANDOM, runs=6)  # 12 runs
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "sensorless", "study", str(study_file), "--out", str(out),
           "--workers", "1"]  # fmt: skip
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)  # fmt: skip
    deadline = time.monotonic() + 120
    while len(list((out / "runs").glob("*.json"))) < 3 and time.monotonic() < deadline:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done = len(list((out / "runs").glob("*.json")))
    assert 3 <= done < 12, done  # killed midway
    assert not (out / "results.parquet").exists()
    resumed = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert resumed.returncode == 0, resumed.stderr
    assert f"{12 - done} to run" in resumed.stdout
    rows = table(out)
    assert [r["run"] for r in rows] == list(range(12))
    fresh = tmp_path / "fresh"
    execute(load_study(study_file), fresh, workers=2, progress=False)
    assert rows == table(fresh)


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ('[grid]\n"observer.Kx" = [1.0]\n', None),
        ('[grid]\n"nosuch.key" = [1.0]\n', r"table 'nosuch' is not in the base scenario"),
        ('[grid]\n"obstacles.3.stiffness" = [1.0]\n', r"obstacles.3 is not in the base"),
        ('[grid]\n"observer.K" = []\n', r"grid.observer.K must be a non-empty list"),
        ('[random]\n"obstacles.0.stiffness" = { dist = "gamma" }\n', r"dist must be one of"),
        (
            '[random]\n"obstacles.0.stiffness" = { dist = "uniform", low = 1 }\n',
            r"random.obstacles.0.stiffness.high is missing",
        ),
        (
            '[random]\n"obstacles.0.mass" = { dist = "loguniform", low = 0, high = 1 }\n',
            r"loguniform needs 0 < low < high",
        ),
        ("[other]\n", r"unknown table \[other\]"),
        (
            '[random]\n"observer.K" = { dist = "uniform", low = 1, high = 2, size = 0 }\n',
            r"random.observer.K.size must be an integer >= 1",
        ),
        (GRID + '[analysis]\nroc_by = ["observer.K"]\n', r"analysis.roc_by: 'observer.K' is not"),
        (GRID + "[analysis]\ndelay_window = 0\n", r"analysis.delay_window must be in \(0, inf\)"),
        (
            GRID + "[analysis]\nfalse_alarm_target = 1.5\n",
            r"false_alarm_target must be in \[0, 1\)",
        ),
        (GRID + "[analysis]\nspeed_bins = [0.5, 0.2]\n", r"analysis.speed_bins must be >= 2"),
        (GRID + "[analysis]\nbins = 3\n", r"unknown key analysis.bins"),
    ],
)
def test_bad_study_files_are_refused_by_key(tmp_path, body: str, message: str | None) -> None:
    path = write(tmp_path, body)
    if message is None:  # a new key in an existing table is the scenario's to refuse
        out = tmp_path / "out"
        execute(load_study(path), out, workers=1, progress=False)
        assert "unknown key observer.Kx" in table(out)[0]["error"]
        return
    with pytest.raises(ConfigError, match=message):
        load_study(path)


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "sensorless", "study", *args],
        capture_output=True, text=True, check=False,
    )  # fmt: skip


def test_the_cli_refuses_a_file_as_out_and_a_missing_base(tmp_path) -> None:
    study = write(tmp_path, GRID)
    (tmp_path / "file").write_text("x")
    proc = cli(str(study), "--out", str(tmp_path / "file"))
    assert proc.returncode == 2 and "is a file" in proc.stderr
    (tmp_path / "study.toml").write_text('[study]\nname = "t"\nbase = "nope.toml"\n')
    proc = cli(str(study), "--out", str(tmp_path / "o"))
    assert proc.returncode == 2 and "study.base: no file" in proc.stderr


def _free_port() -> int:
    import socket

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def test_a_local_dask_cluster_gives_the_rows_of_the_local_run(tmp_path) -> None:
    """A real cluster: a `dask scheduler` and two `dask worker` processes on 127.0.0.1."""
    from distributed import Client

    dask = Path(sys.executable).with_name("dask")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    common = {"cwd": tmp_path, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL,
              "start_new_session": True}  # fmt: skip
    procs = [subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port",
                               str(port), "--no-dashboard"], **common)]  # fmt: skip
    try:
        worker = [str(dask), "worker", address, "--nworkers", "1", "--nthreads", "1",
                  "--no-dashboard"]  # fmt: skip
        procs += [subprocess.Popen(worker, **common) for _ in range(2)]
        with Client(address, timeout="60s") as client:
            client.wait_for_workers(2, timeout=60)
            assert len(client.scheduler_info()["workers"]) == 2
        study_file = write(tmp_path, GRID + RANDOM)
        proc = cli(str(study_file), "--out", str(tmp_path / "cluster"), "--scheduler", address)
        assert proc.returncode == 0, proc.stderr
        local = tmp_path / "local"
        execute(load_study(study_file), local, workers=2, progress=False)
        assert table(tmp_path / "cluster") == table(local)
    finally:
        for p in procs:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    both = cli(str(study_file), "--out", str(tmp_path / "x"), "--scheduler", address,
               "--workers", "2")  # fmt: skip
    assert both.returncode == 2 and "give one" in both.stderr


def test_per_joint_draws_and_columns_of_later_rows_are_kept(tmp_path) -> None:
    """size = n draws a list; a key only later rows carry (here: the location isolation of
    the runs that touched) is still a column (pyarrow's from_pylist keeps the first row's)."""
    body = (
        '[grid]\n"obstacles.0.center" = [[5.0, 5.0, 5.0], [0.244219, 0.397703, 0.564167]]\n'
        '[random]\n"observer.K" = { dist = "uniform", low = 400, high = 600, size = 7 }\n'
    )
    study = load_study(write(tmp_path, body, runs=1))
    assert len(study.parameters(0)["observer.K"]) == 7
    out = tmp_path / "out"
    execute(study, out, workers=1, progress=False)
    rows = table(out)
    assert rows[0]["contact_onset_s"] is None and rows[1]["contact_onset_s"] is not None
    assert rows[0]["isolated_link_location"] is None  # a column: the second run had it
    assert rows[1]["isolated_link_location"] == rows[1]["true_link"] == 7
    assert rows[1]["approach_speed_mps"] > 0.3
    assert rows[1]["param.observer.K"] == study.parameters(1)["observer.K"]
