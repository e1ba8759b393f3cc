"""The locked set-up: what uv.lock pins and what the package's own metadata promises."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
LOCK = tomllib.loads((ROOT / "uv.lock").read_text(encoding="utf-8"))


def _name(requirement: str) -> str:
    """The normalized project name of a PEP 508 requirement (PEP 503)."""
    match = re.match(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)", requirement)
    assert match is not None, requirement
    return re.sub(r"[-_.]+", "-", match.group(1)).lower()


def _requirements() -> dict[str, list[str]]:
    project = PYPROJECT["project"]
    out = {"dependencies": project["dependencies"]}
    for extra, reqs in project["optional-dependencies"].items():
        out[f"optional-dependencies.{extra}"] = [r for r in reqs if _name(r) != "sensorless"]
    out["build-system.requires"] = PYPROJECT["build-system"]["requires"]
    out["dependency-groups.build"] = PYPROJECT["dependency-groups"]["build"]
    return out


def test_the_build_group_installs_every_build_requirement() -> None:
    """`make` builds without isolation from the build group: it must hold what
    [build-system] asks for, or the editable build would miss it."""
    group = {_name(r) for r in PYPROJECT["dependency-groups"]["build"]}
    missing = {_name(r) for r in PYPROJECT["build-system"]["requires"]} - group
    assert not missing, f"[dependency-groups] build lacks {sorted(missing)}"


def test_the_lock_pins_every_requirement_and_its_dependencies() -> None:
    locked = {p["name"]: p for p in LOCK["package"]}
    for where, reqs in _requirements().items():
        for req in reqs:
            assert _name(req) in locked, f"{where}: {req} is not in uv.lock (run make lock)"
    # transitively: every dependency of a locked package is locked too, with a version
    for package in locked.values():
        assert "version" in package, package["name"]
        for dep in package.get("dependencies", []):
            assert dep["name"] in locked, f"{package['name']} needs {dep['name']}"


def test_the_package_metadata_pins_no_user() -> None:
    """A library keeps ranges: the pins are uv.lock's, for this project's own set-up."""
    for where, reqs in _requirements().items():
        if where.startswith(("dependencies", "optional-dependencies")):
            for req in reqs:
                assert "==" not in req, f"{where}: {req}"
