"""The README's core example runs as printed and says what it claims."""

from __future__ import annotations

import re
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
