"""Robot description files shipped with the package."""

from __future__ import annotations

import functools
from pathlib import Path

ROBOTS_DIR = Path(__file__).resolve().parent
PLANAR_2R_URDF = ROBOTS_DIR / "planar_2r.urdf"


@functools.lru_cache(maxsize=64)
def example_robot_data_urdf(relative: str) -> Path:
    """Path of a URDF shipped by the ``example-robot-data`` package, e.g.
    ``"panda_description/urdf/panda.urdf"``; ``FileNotFoundError`` naming it if absent."""
    from importlib.metadata import PackageNotFoundError, distribution

    try:
        dist = distribution("example-robot-data")
    except PackageNotFoundError as exc:
        raise FileNotFoundError(
            "package example-robot-data is not installed: pip install 'sensorless[robots]'"
        ) from exc
    suffix = "robots/" + relative.lstrip("/")
    for f in dist.files or ():
        if str(f).endswith(suffix):
            return Path(str(dist.locate_file(f)))
    raise FileNotFoundError(f"example-robot-data has no file {relative!r}")
