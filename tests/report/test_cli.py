"""`sensorless run`: outputs on success, clear errors and no complete-looking output on failure."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import PAPER_SCENARIO

REQUIRED = [
    "contact_onset_s", "detection_s", "false_alarms", "isolated_link", "switch_s", "f_mean",
    "f_peak_to_peak_rel", "s_rms_error", "normal_force_mean", "normal_force_peak_to_peak_rel",
    "contact_angle_excursion_deg", "contact_lost", "max_abs_tau_nm",
    "identified_contact_distance_m", "true_contact_distance_m", "identified_normal_force_n",
    "true_normal_force_n", "hybrid_window_s", "contact_angle_excursion_limit_deg",
    "contact_angle_excursion_expected_deg",
]  # fmt: skip
FIGURES = [
    "stroboscopic.png", "residuals.png", "joint_velocities.png", "force_norm.png", "s.png",
    "contact_force.png", "contact_angle.png", "torques.png", "timeline.png",
]  # fmt: skip


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "sensorless", *args], capture_output=True, text=True, check=False
    )


def test_run_writes_log_figures_and_summary(tmp_path: Path) -> None:
    # a 6 s version of the paper run: long enough to detect and switch
    text = PAPER_SCENARIO.read_text().replace("duration = 20.0", "duration = 6.0")
    text = text.replace("settle_after_switch = 6.0", "settle_after_switch = 1.0")
    scen = tmp_path / "short.toml"
    scen.write_text(text)
    out = tmp_path / "out"
    proc = _cli("run", str(scen), "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert set(REQUIRED) <= set(summary)
    assert summary["isolated_link"] == 2
    for name in FIGURES:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    header = (out / "log.csv").read_text().splitlines()[0].split(",")
    assert {"t", "q_1", "q_meas_2", "tau_c_1", "r_2", "r_ref_1", "phase", "contact_force_3"} <= set(
        header
    )
    data = np.loadtxt(out / "log.csv", delimiter=",", skiprows=1)
    assert data.shape == (6001, len(header))
    assert not list(out.glob("*.partial*"))


def test_bad_scenario_is_a_named_error_and_writes_nothing(tmp_path: Path) -> None:
    scen = tmp_path / "bad.toml"
    scen.write_text(PAPER_SCENARIO.read_text().replace("K = [50.0, 50.0]", "K = [50.0, -5.0]"))
    out = tmp_path / "out"
    proc = _cli("run", str(scen), "--out", str(out))
    assert proc.returncode == 2
    assert "observer.K must be > 0" in proc.stderr
    assert not (out / "summary.json").exists()


def test_version() -> None:
    from sensorless import __version__

    proc = _cli("--version")
    assert proc.returncode == 0 and proc.stdout.strip() == f"sensorless {__version__}"


def test_missing_extra_is_named(tmp_path: Path) -> None:
    # run the CLI with matplotlib unavailable: a one-line error naming the extra, no output
    code = (
        "import sys\n"
        "class Block:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] == 'matplotlib':\n"
        "            raise ModuleNotFoundError(f'No module named {name!r}', name=name)\n"
        "sys.meta_path.insert(0, Block())\n"
        "from sensorless.cli import main\n"
        f"args = ['run', {str(PAPER_SCENARIO)!r}, '--out', {str(tmp_path / 'o')!r}]\n"
        "raise SystemExit(main(args))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert proc.returncode == 2
    assert "pip install 'sensorless[plot]'" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "o").exists()


def test_run_removes_stale_outputs_of_an_earlier_run(tmp_path: Path) -> None:
    # a folder that held a paper run: its 2R-only figures must not sit beside a Panda run
    panda = PAPER_SCENARIO.parent / "panda" / "free_motion.toml"
    text = panda.read_text().replace("duration = 3.0", "duration = 0.05")
    scen = tmp_path / "short.toml"
    scen.write_text(text)
    out = tmp_path / "out"
    out.mkdir()
    for stale in ("stroboscopic.png", "contact_angle.png", "summary.json"):
        (out / stale).write_text("from an earlier run")
    proc = _cli("run", str(scen), "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert not (out / "stroboscopic.png").exists() and not (out / "contact_angle.png").exists()
    assert json.loads((out / "summary.json").read_text())["scenario"] == "panda_free_motion"
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no staging


def test_a_folder_with_files_of_the_user_is_refused_untouched(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    (out / "summary.json").write_text("{}")
    proc = _cli("run", str(PAPER_SCENARIO), "--out", str(out))
    assert proc.returncode == 2 and "holds 'notes.txt'" in proc.stderr
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt", "summary.json"]
    assert (out / "summary.json").read_text() == "{}"


def test_a_failed_run_leaves_the_previous_results_whole(tmp_path: Path) -> None:
    # a good run, then a run that fails half way (the plant diverges): the folder is as it was
    text = PAPER_SCENARIO.read_text().replace("duration = 20.0", "duration = 1.0")
    good = tmp_path / "good.toml"
    good.write_text(text)
    out = tmp_path / "out"
    assert _cli("run", str(good), "--out", str(out)).returncode == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("stiffness = 50.0", "stiffness = 1e12"))
    proc = _cli("run", str(bad), "--out", str(out))
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_a_file_that_appears_in_out_during_the_run_is_not_lost(tmp_path: Path) -> None:
    from sensorless.config import ConfigError
    from sensorless.files import staged_folder

    out = tmp_path / "out"
    out.mkdir()
    with (
        pytest.raises(ConfigError, match=r"holds 'late\.txt'.*the new results are kept in"),
        staged_folder(out, ("summary.json",)) as stage,
    ):
        (stage / "summary.json").write_text("{}")
        (out / "late.txt").write_text("written by someone else meanwhile")
    assert (out / "late.txt").read_text().startswith("written")
    kept = [p for p in tmp_path.iterdir() if p.name.startswith(".sensorless-")]
    assert len(kept) == 1 and (kept[0] / "summary.json").exists()


def test_the_staging_folder_of_a_killed_run_is_removed_by_the_next(tmp_path: Path) -> None:
    """SIGKILL leaves ``.sensorless-<pid>-….partial`` beside ``--out`` (nothing can run on a
    SIGKILL); the next command removes it, says so, and leaves a live command's alone."""
    import os
    import signal
    import time

    cmd = [sys.executable, "-m", "sensorless", "run", str(PAPER_SCENARIO), "--out",
           str(tmp_path / "out")]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while not list(tmp_path.glob(".sensorless-*.partial")) and time.monotonic() < deadline:
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    (stale,) = tmp_path.glob(".sensorless-*.partial")
    assert stale.name.startswith(f".sensorless-{proc.pid}-") and not (tmp_path / "out").exists()
    live = tmp_path / f".sensorless-{os.getpid()}-x.partial"  # this process's: alive
    live.mkdir()
    short = tmp_path / "short.toml"
    short.write_text(PAPER_SCENARIO.read_text().replace("duration = 20.0", "duration = 0.2"))
    again = subprocess.run([*cmd[:4], str(short), *cmd[5:]], capture_output=True, text=True)
    assert again.returncode == 0, again.stderr
    assert f"note: removed {stale}, left by a command that was killed" in again.stderr
    assert not stale.exists() and live.is_dir() and (tmp_path / "out" / "summary.json").is_file()
