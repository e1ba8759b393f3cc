"""`sensorless study`: seeded independent runs, a row per run (errors included), resumable
after a kill with no duplicate or lost row, every bad study file refused by key."""

from __future__ import annotations

import json
import os
import re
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


HIT_BASE = ROOT / "studies" / "panda" / "base.toml"


def write_hit(tmp: Path, body: str, allow: str = "") -> Path:
    """A study of the Panda base with a ``[hit]``, 0.3 s long; ``allow``: a study line."""
    base = HIT_BASE.read_text().replace("after = 0.2 ", "after = 0.05")
    (tmp / "base.toml").write_text(base, encoding="utf-8")
    path = tmp / "study.toml"
    path.write_text(f'[study]\nname = "t"\nbase = "base.toml"\n{allow}\n' + body)
    return path


UNREACHABLE = '[grid]\n"hit.speed" = [0.3, 5.0]\n'  # 5 m/s needs a move under 0.5 s


def test_a_failed_run_is_a_row_with_its_error_and_the_study_exits_non_zero(tmp_path) -> None:
    """What only a run can find (here a hit the arm cannot reach at 5 m/s) is an error row;
    the command says how many failed and why, and exits 2 unless allow_failed tolerates it."""
    out = tmp_path / "out"
    execute(load_study(write_hit(tmp_path, UNREACHABLE)), out, workers=1, progress=False)
    ok, bad = table(out)
    assert ok["error"] is None
    assert "hit.speed = 5.0 m/s needs a move time" in bad["error"]
    proc = cli(str(tmp_path / "study.toml"), "--out", str(tmp_path / "cli"), "--workers", "1")
    assert proc.returncode == 2, proc.stderr
    expect = r"error: study: 1 of 2 runs failed \(50\.0%.*1 × like run 1: ConfigError: hit\.speed"
    assert re.search(expect + r" = 5\.0 m/s needs a move time", proc.stderr), proc.stderr
    assert (tmp_path / "cli" / "results.parquet").is_file()  # the rows are kept
    write_hit(tmp_path, UNREACHABLE, "allow_failed = 0.5")
    proc = cli(str(tmp_path / "study.toml"), "--out", str(tmp_path / "allowed"), "--workers", "1")
    assert proc.returncode == 0 and "warning: study: 1 of 2 runs failed" in proc.stderr


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ('[grid]\n"simulation.durration" = [1.0]\n', r"2 of 2 runs|unknown key simulation\.dur"),
        ('[grid]\n"sensors.sed" = [1, 2]\n', r"unknown key sensors\.sed"),
        ('[grid]\n"simulation.duration" = ["one second"]\n', r"simulation\.duration must be a n"),
        ('[grid]\n"simulation" = [1.0]\n', r"'simulation' names a table of the scenario"),
        ('[grid]\n"observer.K" = [[1.0, 1.0], [1.0, 1.0, 1.0]]\n', r"1 of 2 runs cannot be built"),
        ('[grid]\n"simulation.duration" = [2.0, 1.5004]\n', r"whole number of plant\.step|period"),
    ],
)
def test_a_study_no_run_of_which_can_be_built_is_refused_before_any_run(
    tmp_path, body: str, message: str
) -> None:
    path = tmp_path / "study.toml"
    path.write_text(
        f'[study]\nname = "t"\nbase = "{ROOT / "scenarios" / "paper_2r.toml"}"\n' + body
    )
    with pytest.raises(ConfigError, match=message):
        load_study(path)
    proc = cli(str(path), "--out", str(tmp_path / "out"))
    assert proc.returncode == 2 and "error:" in proc.stderr, proc.stderr
    assert not (tmp_path / "out").exists()


def test_a_base_scenario_that_does_not_validate_is_refused(tmp_path) -> None:
    base = (ROOT / "scenarios" / "paper_2r.toml").read_text()
    (tmp_path / "b.toml").write_text(
        base + "\n[plant.friction]\nviscous = [-1.0, 0.0]\ncoulomb = [0.0, 0.0]\n"
    )
    path = tmp_path / "study.toml"
    path.write_text('[study]\nname = "t"\nbase = "b.toml"\n[grid]\n"sensors.seed" = [1]\n')
    with pytest.raises(ConfigError, match=r"study\.base .*plant\.friction\.viscous"):
        load_study(path)


def test_a_folder_of_another_study_is_refused_naming_the_difference(tmp_path) -> None:
    study = load_study(write(tmp_path, GRID))
    out = tmp_path / "out"
    execute(study, out, workers=1, progress=False)
    assert json.loads((out / "study.json").read_text())["runs"] == 2
    other = load_study(write(tmp_path, GRID.replace('"stop2", ', "")))  # half the runs
    with pytest.raises(ConfigError, match=r"made by another study \(the study file differs: gri"):
        execute(other, out, workers=1, progress=False)
    reseeded = write(tmp_path, GRID).read_text().replace("seed = 4", "seed = 5")
    (tmp_path / "study.toml").write_text(reseeded)
    with pytest.raises(ConfigError, match=r"study\.seed = 5 here, 4 there"):
        execute(load_study(tmp_path / "study.toml"), out, workers=1, progress=False)
    assert len(table(out)) == 2  # untouched


def test_a_damaged_run_file_is_run_again_and_a_foreign_one_refused(tmp_path) -> None:
    study = load_study(write(tmp_path, GRID))
    out = tmp_path / "out"
    execute(study, out, workers=1, progress=False)
    before = table(out)
    (out / "runs" / "000001.json").write_text("")
    execute(study, out, workers=1, progress=False)
    assert table(out) == before
    (out / "runs" / "000007.json").write_text(json.dumps({"run": 7}))
    with pytest.raises(ConfigError, match=r"000007\.json is not a run of this study"):
        execute(study, out, workers=1, progress=False)


def test_an_unreachable_scheduler_is_named_and_leaves_no_folder(tmp_path) -> None:
    proc = cli(str(write(tmp_path, GRID)), "--out", str(tmp_path / "o"), "--scheduler",
               f"tcp://127.0.0.1:{_free_port()}")  # fmt: skip
    assert proc.returncode == 2 and "--scheduler tcp://127.0.0.1" in proc.stderr, proc.stderr
    assert "cannot connect" in proc.stderr and not (tmp_path / "o").exists()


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
        ('[grid]\n"observer.Kx" = [1.0]\n', r"unknown key observer\.Kx"),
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
        (
            '[random]\n"obstacles.0.mass" = { dist = "uniform", low = 2, high = 1 }\n',
            r"random.obstacles.0.mass: dist = 'uniform' needs low < high, got low = 2",
        ),
        (
            '[random]\n"obstacles.0.mass" = { dist = "normal", mean = 1, std = -5 }\n',
            r"random.obstacles.0.mass.std must be >= 0, got -5",
        ),
        (
            '[random]\n"obstacles.0.mass" = { dist = "uniform", low = "a", high = "b" }\n',
            r"random.obstacles.0.mass.low must be a finite number, got 'a'",
        ),
        (
            '[random]\n"sensors.seed" = { dist = "integers", low = 0.5, high = 4 }\n',
            r"random.sensors.seed.low must be an integer",
        ),
        (
            '[random]\n"obstacles.0.mass" = { dist = "uniform", lo = 1, high = 2 }\n',
            r"unknown key random.obstacles.0.mass.lo",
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
        '[grid]\n"obstacles.0.center" = [[5.0, 5.0, 5.0], [0.191598, 0.456286, 0.658027]]\n'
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


# ------------------------------------------------------------------ random study files
def _schema_keys() -> list[str]:
    """Every dotted key a study may vary: each scenario table's fields, the first
    obstacle's, and a few that are not keys at all."""
    import dataclasses

    from sensorless.sim.scenario import _TABLES
    from sensorless.sim.scenario_tables import ObstacleTable

    keys = [f"{t}.{f.name}" for t, cls in _TABLES.items() for f in dataclasses.fields(cls)]
    keys += [f"obstacles.0.{f.name}" for f in dataclasses.fields(ObstacleTable)]
    return [*sorted(keys), "simulation", "obstacles", "obstacles.3.mass", "nosuch.key", "name"]


def _toml(value: object) -> str:
    """A value as TOML (what tomllib reads back as it)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if value != value:
            return "nan"
        return repr(value) if abs(value) != float("inf") else ("inf" if value > 0 else "-inf")
    if isinstance(value, int | str):
        return json.dumps(value) if isinstance(value, str) else str(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    assert isinstance(value, dict)
    return "{ " + ", ".join(f"{json.dumps(k)} = {_toml(v)}" for k, v in value.items()) + " }"


def _study_files():
    from hypothesis import strategies as st

    scalar = st.one_of(
        st.booleans(),
        st.integers(-(2**63), 2**63 - 1),
        st.integers(-3, 60),
        st.floats(allow_nan=True, allow_infinity=True),
        st.floats(-1.0, 100.0),
        st.text(max_size=8),
        st.sampled_from(["stop2", "torque_reflex", "hybrid", "differentiated", "exact"]),
    )
    value = st.one_of(
        scalar, st.lists(scalar, max_size=3), st.lists(st.floats(0, 60), min_size=2, max_size=2)
    )
    key = st.sampled_from(_schema_keys())
    dist = st.fixed_dictionaries(
        {"dist": st.sampled_from(["uniform", "loguniform", "normal", "integers", "choice", "x"])},
        optional={
            "low": scalar, "high": scalar, "mean": scalar, "std": scalar,
            "values": st.lists(scalar, max_size=3), "size": st.integers(-1, 3),
        },
    )  # fmt: skip
    valid = st.sampled_from(  # grids that run, so that exit 0 is tried too
        [
            {"sensors.seed": [1, 2]},
            {"obstacles.0.stiffness": [1e3, 1e4]},
            {"detection.thresholds": [[0.02, 0.02], [0.05, 0.05]]},
            {"free_motion.on_collision": ["stop2", "torque_reflex"]},
        ]
    )
    return st.fixed_dictionaries(
        {
            "grid": st.one_of(
                valid, st.dictionaries(key, st.lists(value, min_size=0, max_size=2), max_size=2)
            ),
            "random": st.dictionaries(key, dist, max_size=2),
            "runs": st.integers(0, 2),
        }
    )


def test_any_study_file_is_rows_or_a_message_never_an_internal_error() -> None:
    """Random study files over the 2R paper scenario (0.2 s runs): keys drawn from the
    scenario schema, values of any type. Each ends with exit 0 and one row per run, or exit
    2 and one error line; never exit 3 (a bug) or a traceback."""
    import contextlib
    import io
    import tempfile

    from hypothesis import HealthCheck, given, settings

    from sensorless import cli

    base = (
        (ROOT / "scenarios" / "paper_2r.toml")
        .read_text()
        .replace("duration = 20.0", "duration = 0.2")
    )

    codes: list[int] = []

    @settings(max_examples=60, deadline=None, derandomize=True,  # CI: the same 60 each run
              suppress_health_check=[HealthCheck.too_slow])  # fmt: skip
    @given(_study_files())
    def check(doc: dict) -> None:
        text = f'[study]\nname = "h"\nbase = "b.toml"\nruns = {doc["runs"]}\n'
        for table in ("grid", "random"):
            if doc[table]:
                text += f"[{table}]\n" + "".join(
                    f"{json.dumps(k)} = {_toml(v)}\n" for k, v in doc[table].items()
                )
        with tempfile.TemporaryDirectory() as tmp:
            (Path(tmp) / "b.toml").write_text(base)
            (Path(tmp) / "s.toml").write_text(text)
            err, out = io.StringIO(), io.StringIO()
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
                code = cli.main(["study", f"{tmp}/s.toml", "--out", f"{tmp}/o", "--workers", "1"])
            lines = [ln for ln in err.getvalue().splitlines() if "error:" in ln]
            assert code in (0, 2), (text, err.getvalue())
            assert "Traceback" not in err.getvalue()
            codes.append(code)
            if code == 2:
                assert len(lines) == 1, (text, err.getvalue())
            else:
                assert not lines
                study = load_study(Path(tmp) / "s.toml")
                assert len(pq.read_table(Path(tmp) / "o" / "results.parquet")) == study.size

    check()
    assert {0, 2} <= set(codes), codes  # both ends were reached
