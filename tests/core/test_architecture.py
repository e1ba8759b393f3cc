"""The core must import with the simulator, reports and plotting unavailable; the offline
log analysis (what runs next to a real robot) must import without the simulator."""

from __future__ import annotations

import subprocess
import sys

CODE = """
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in {'matplotlib', 'mujoco'} or name.startswith(
            ('sensorless.sim', 'sensorless.report', 'sensorless.cli', 'sensorless.offline')):
            raise ImportError('blocked: ' + name)
        return None
sys.meta_path.insert(0, Block())
import sensorless.core as core
m = core.Planar2R()
obs = core.MomentumObserver(m, 50.0)
obs.reset(0.0, [0.1, 0.2], [0.0, 0.0])
print(obs.update(1e-3, [0.1, 0.2], [0.0, 0.0], m.g([0.1, 0.2])))
"""


def _python(code: str) -> str:
    """Run ``code`` in a fresh interpreter; its stdout (it must succeed)."""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def test_core_imports_without_simulator() -> None:
    assert "[0. 0.]" in _python(CODE).replace("-0.", "0.")


OFFLINE = """
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] == 'mujoco' or name.startswith('sensorless.sim'):
            raise ImportError('blocked: ' + name)
        return None
sys.meta_path.insert(0, Block())
import sensorless.offline.analysis, sensorless.offline.analysis_figures
import sensorless.core.thresholds, sensorless.core.batch
print('ok')
"""


def test_offline_analysis_imports_without_simulator() -> None:
    assert "ok" in _python(OFFLINE)


def test_core_tests_import_no_simulator() -> None:
    # tests/core holds the core to derivations alone; closed-loop checks live in tests/sim
    import ast
    from pathlib import Path

    for path in sorted(Path(__file__).parent.glob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            for name in names:
                assert not name.startswith(("sensorless.sim", "sensorless.report", "helpers")), (
                    f"{path.name} imports {name}"
                )


MATPLOTLIB_UNTOUCHED = """
import sys
import sensorless.report.figures, sensorless.offline.analysis_figures, sensorless.cli
assert "matplotlib.pyplot" not in sys.modules, "pyplot imported"
print("ok")
"""


def test_no_module_forces_a_matplotlib_backend() -> None:
    assert "ok" in _python(MATPLOTLIB_UNTOUCHED)


def test_no_module_imports_a_private_name_of_another() -> None:
    """``from sensorless.x import _y`` reaches into another module's insides: what a module
    shares it names without an underscore (the import arrows themselves are checked by
    lint-imports, from pyproject.toml, in ``make test``)."""
    import ast
    from pathlib import Path

    src = Path(__file__).resolve().parents[2] / "src" / "sensorless"
    found = []
    for path in sorted(src.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("sensorless"):
                found += [
                    f"{path.relative_to(src)}: {node.module}.{a.name}"
                    for a in node.names
                    if a.name.startswith("_") and not a.name.startswith("__")
                ]
    assert found == [], found


def test_no_issue_numbers_in_code_or_comments() -> None:
    """A reader has the code, not the tracker: an issue's number tells them nothing."""
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    pattern = re.compile(r"\bissues? ?#?\d+", re.IGNORECASE)
    found = [
        f"{path.relative_to(root)}:{i}"
        for folder in ("src", "tests", "benchmarks", "scenarios", "studies", "native")
        for path in sorted((root / folder).rglob("*"))
        if path.suffix in {".py", ".toml", ".cpp", ".hpp", ".txt"} and path.is_file()
        for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1)
        if pattern.search(line)
    ]
    assert found == [], found
