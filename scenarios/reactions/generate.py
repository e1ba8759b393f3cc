"""Write the reactions study's scenarios: for each speed (0.25, 0.5, 1.0 m/s) a hit of the
Panda's link 7 by `sensorless scenario new`, as a transient and as a clamping case
(:mod:`sensorless.report.reactions`). Another arm or link: pass the URDF spec and the link.
Run from the repository root:

    .venv/bin/python scenarios/reactions/generate.py [URDF_SPEC LINK]
"""

from __future__ import annotations

import sys
from pathlib import Path

from sensorless.report.reactions import ARM, LINK, scenario_texts

HERE = Path(__file__).resolve().parent

if __name__ == "__main__":
    arm, link = (sys.argv[1], sys.argv[2]) if len(sys.argv) > 2 else (ARM, LINK)
    for name, text in scenario_texts(arm, link).items():
        (HERE / name).write_text(text, encoding="utf-8")
        print(f"wrote {HERE / name}")
