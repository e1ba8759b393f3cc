"""Study throughput: runs per second of the same runs of the Panda robustness campaign on 1
local worker (the baseline), 2 local workers and a Dask cluster (a ``dask scheduler`` and two
``dask worker`` processes on 127.0.0.1), with Dask's statistical profiler on (its default)
and off, in one sitting; ratios against the 1-worker rate.

Run: ``.venv/bin/python benchmarks/bench_study.py [RUNS]`` (default 60). Not a test.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from sensorless.study import execute, load_study

ROOT = Path(__file__).resolve().parents[1]
STUDY = ROOT / "studies" / "panda" / "robustness.toml"


def _study(tmp: Path, runs: int) -> Path:
    text = STUDY.read_text(encoding="utf-8").replace("runs = 1000", f"runs = {runs}")
    text = text.replace('base = "base.toml"', f'base = "{STUDY.parent / "base.toml"}"')
    path = tmp / "study.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _timed(study, out: Path, **kw) -> float:
    t0 = time.perf_counter()
    execute(study, out, progress=False, **kw)
    return time.perf_counter() - t0


def _on_cluster(study, out: Path, profiler: str) -> float:
    """Seconds for ``study`` on a fresh local cluster whose workers run Dask's statistical
    profiler (``profiler = "True"``, Dask's default: a stack sample every 10 ms) or not."""
    dask = Path(sys.executable).with_name("dask")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED": profiler}
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "cwd": out.parent,
             "env": env}  # fmt: skip
    procs = [subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port",
                               str(port), "--no-dashboard"], **quiet)]  # fmt: skip
    try:
        worker = [str(dask), "worker", address, "--nworkers", "1", "--nthreads", "1",
                  "--no-dashboard"]  # fmt: skip
        procs += [subprocess.Popen(worker, **quiet) for _ in range(2)]
        from distributed import Client

        with Client(address, timeout="60s") as client:
            client.wait_for_workers(2, timeout=60)
            client.run(lambda: __import__("sensorless.sim.runner"))  # warm the workers
        return _timed(study, out, scheduler=address)
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            p.wait(timeout=30)


def main() -> None:
    runs = int(sys.argv[1]) if len(sys.argv) > 1 else 60
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        study = load_study(_study(tmp, runs))
        execute(study, tmp / "warm", workers=1, progress=False)  # imports, caches, page cache
        rates = {}
        rates["1 local worker"] = runs / _timed(study, tmp / "w1", workers=1)
        rates["2 local workers"] = runs / _timed(study, tmp / "w2", workers=2)
        for label, profiler in (("Dask cluster, 2 workers", "True"),
                                ("Dask, 2 workers, no profiler", "False")):  # fmt: skip
            rates[label] = runs / _on_cluster(study, tmp / label.replace(" ", "_"), profiler)
    base = rates["1 local worker"]
    print(f"{runs} runs of {STUDY.relative_to(ROOT)}")
    print(f"{'':26s} {'runs/s':>8s} {'vs 1 worker':>12s}")
    for name, rate in rates.items():
        print(f"{name:26s} {rate:8.2f} {rate / base:11.2f}x")


if __name__ == "__main__":
    main()
