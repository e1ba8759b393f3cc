"""Every reaction strategy against a transient and a clamping hit of the Panda's link 7 at
0.25, 0.5 and 1.0 m/s in MuJoCo (:mod:`sensorless.report.reactions`): writes the table and
the contact-force figure. Run from the repository root (about 25 s on 2 cores):

    .venv/bin/python studies/reactions.py [DIR] [WORKERS]     # DIR: out/reactions
"""

from __future__ import annotations

import sys
from pathlib import Path

from sensorless.report.reactions import study

if __name__ == "__main__":
    target = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("out") / "reactions"
    workers = int(sys.argv[2]) if len(sys.argv) > 2 else 2
    study(target, workers)
    print((target / "table.md").read_text())
