"""Robot description files shipped with the package."""

from __future__ import annotations

from pathlib import Path

ROBOTS_DIR = Path(__file__).resolve().parent
PLANAR_2R_URDF = ROBOTS_DIR / "planar_2r.urdf"
