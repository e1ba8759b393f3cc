"""The README's core example runs as printed and says what it claims."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_core_example_runs() -> None:
    text = README.read_text(encoding="utf-8")
    block = re.search(
        r"```python\n(import numpy as np\nfrom sensorless.core import Coll.*?)```", text, re.S
    )
    assert block is not None
    code = block.group(1) + (
        "\nassert rec.link == 2 and rec.collision and not mon.collision"
        "\nassert len(mon.collisions) == 1 and mon.collisions[0].recovered_by == 'operator'"
        "\nassert abs(rec.r[1] - 0.1 * (1 - np.exp(-50 * (t - 0.1)))) < 2e-3"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr


# ------------------------------------------------------ every snippet and command as written
ROOT = README.parent
SKIPPED = {"make test"}  # the command that runs this very test: it would run itself


def _blocks(lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", README.read_text(encoding="utf-8"), re.S)


def test_every_python_snippet_runs() -> None:
    blocks = _blocks("python")
    assert len(blocks) >= 2
    for code in blocks:
        proc = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, check=False, cwd=ROOT
        )
        assert proc.returncode == 0, f"{code}\n{proc.stderr}"


def test_every_shell_command_runs_as_written(tmp_path: Path) -> None:
    """Each ``sh`` block of the README, run by bash exactly as printed (``set -e``), in a
    fresh folder that has the repository's ``.venv``, ``examples``, ``Makefile``,
    ``pyproject.toml``, ``uv.lock``, the pinned uv (``.uv``) and native sources (the
    install's inputs) and a copy of ``scenarios`` (``generate.py`` rewrites it), so that
    every ``out/…`` the README names is made by its own commands. About 100 s: they are the
    README's own workflows (the paper run, the reactions study, a small study, the UR10e
    calibration, a generated UR5 hit, the Panda runs and their re-derived placements), run
    in sequence as a user would."""
    # .venv: the venv running this suite (`make test-latest` runs it in .venv-latest)
    (tmp_path / ".venv").symlink_to(Path(sys.prefix))
    for name in (
        ".uv",
        "uv.lock",
        "examples",
        "Makefile",
        "pyproject.toml",
        "src",
        "CMakeLists.txt",
        "README.md",  # the package's readme: a stale install is rebuilt from these inputs
        "studies",
        "native",
    ):
        (tmp_path / name).symlink_to(ROOT / name)
    shutil.copytree(ROOT / "scenarios", tmp_path / "scenarios")
    blocks = _blocks("sh")
    assert len(blocks) >= 4
    # a user's shell, not this make's: `make test-latest` passes VENV=.venv-latest to its
    # sub-make, and MAKEFLAGS would hand it on to the README's `make demo`
    env = {k: v for k, v in os.environ.items() if k not in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL")}
    for block in blocks:
        script = "\n".join(
            ln for ln in block.splitlines() if ln.split("#")[0].strip() not in SKIPPED
        )
        proc = subprocess.run(
            ["bash", "-e", "-c", script],
            cwd=tmp_path, env=env, capture_output=True, text=True, check=False,
        )  # fmt: skip
        assert proc.returncode == 0, f"{script}\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}"
        assert "warning:" not in proc.stderr, proc.stderr
    out = tmp_path / "out"
    for folder in ("paper_2r", "ur10e/push", "ur10e/calibration", "ur5", "panda_hybrid"):
        assert (out / folder / "summary.json").is_file(), folder
    assert (out / "ur10e" / "thresholds.toml").is_file()
    paper = json.loads((out / "paper_2r" / "summary.json").read_text())
    assert paper["isolated_link"] == 2 and paper["warnings"] == []
    # generate.py re-derives the committed scenario files exactly
    for f in (ROOT / "scenarios" / "panda").glob("*.toml"):
        assert (tmp_path / "scenarios" / "panda" / f.name).read_text() == f.read_text(), f.name
