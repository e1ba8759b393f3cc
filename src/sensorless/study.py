"""Studies: one base scenario, what varies, thousands of independent runs, on local
processes or a Dask distributed cluster, parquet results, resumable.

A study file (TOML)::

    [study]
    name = "panda_stiffness"
    base = "../scenarios/panda/panda_link7.toml"   # relative to the study file
    seed = 0            # the study's seed: run i draws from (seed, i)
    runs = 20           # random draws per grid point (1 without [random])

    [grid]              # every combination of these (dotted scenario keys)
    "free_motion.on_collision" = ["stop2", "torque_reflex"]

    [random]            # seeded draws for each run
    "obstacles.0.stiffness" = { dist = "loguniform", low = 1e3, high = 1e5 }
    "sensors.seed" = { dist = "integers", low = 0, high = 1000 }

    [analysis]          # optional: how the report groups (sensorless.report.study)
    roc_by = ["observer.K"]          # one ROC curve per value of these varied keys
    false_alarm_by = ["plant.payload_mass"]   # false-alarm rate against these
    speed_bins = [0.0, 0.3, 0.6, 1.0]         # m/s, approach-speed bins
    delay_window = 0.05                       # s: detected = within this of the onset

Keys are the scenario's, dotted (``table.key``, ``obstacles.<i>.key``); distributions:
``uniform``, ``loguniform``, ``normal`` (``mean``, ``std``), ``integers`` (``low``,
``high`` exclusive), ``choice`` (``values``); ``size = n`` draws a list of ``n`` (a
per-joint key). Runs are independent tasks; run ``i`` is seeded from the study seed and ``i``
alone, so that any subset reproduces. Each finished run is written to ``DIR/runs/<i>.json``
(atomically) as it ends; ``DIR/results.parquet`` (pyarrow; rewritten whole every 30 s while
the study runs, and at its end) gathers them, one row per run: the run index, every varied
key, every summary key that is a scalar or a list of numbers, and ``error`` (a failed or
diverged run is a row with its error, never a lost study). After a kill, the same command
runs only what is missing.
"""

from __future__ import annotations

import copy
import itertools
import json
import math
import os
import sys
import time
import tomllib
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sensorless.config import ConfigError
from sensorless.report.study import AnalysisConfig, analysis_config

NEEDS = {
    "uniform": ("low", "high"),
    "loguniform": ("low", "high"),
    "normal": ("mean", "std"),
    "integers": ("low", "high"),
    "choice": ("values",),
}  # what each distribution table must give
DISTRIBUTIONS = tuple(NEEDS)
GATHER_EVERY = 30.0  # s: results.parquet is rewritten (whole) this often while a study runs


@dataclass(frozen=True)
class Study:
    """A validated study file: ``base`` scenario document, its folder, what varies."""

    name: str
    path: Path
    base: dict[str, Any]
    base_dir: Path
    seed: int
    runs: int
    grid: dict[str, list[Any]]
    random: dict[str, dict[str, Any]]
    analysis: AnalysisConfig = field(default_factory=AnalysisConfig)

    @property
    def size(self) -> int:
        """Number of runs: grid points × draws."""
        return math.prod(len(v) for v in self.grid.values()) * self.runs

    def parameters(self, index: int) -> dict[str, Any]:
        """The varied keys of run ``index`` (grid point, then the run's own draws)."""
        if not 0 <= index < self.size:
            raise IndexError(f"run {index} is not in 0..{self.size - 1}")
        point = list(itertools.product(*self.grid.values()))[index // self.runs]
        params = dict(zip(self.grid, point, strict=True))
        rng = np.random.default_rng([self.seed, index])
        for key, spec in self.random.items():
            params[key] = draw(rng, spec)
        return params

    def document(self, index: int) -> dict[str, Any]:
        """The scenario document of run ``index``."""
        doc = copy.deepcopy(self.base)
        for key, value in self.parameters(index).items():
            set_key(doc, key, value)
        doc["name"] = f"{self.name}_{index:06d}"
        return doc


def draw(rng: np.random.Generator, spec: dict[str, Any]) -> Any:
    """One value from a distribution table (module docstring); ``size``: a list of them."""
    if "size" in spec:
        one = {k: v for k, v in spec.items() if k != "size"}
        return [draw(rng, one) for _ in range(spec["size"])]
    dist = spec["dist"]
    if dist == "uniform":
        return float(rng.uniform(spec["low"], spec["high"]))
    if dist == "loguniform":
        return float(math.exp(rng.uniform(math.log(spec["low"]), math.log(spec["high"]))))
    if dist == "normal":
        return float(rng.normal(spec["mean"], spec["std"]))
    if dist == "integers":
        return int(rng.integers(spec["low"], spec["high"]))
    values = spec["values"]
    return values[int(rng.integers(len(values)))]


def set_key(doc: dict[str, Any], key: str, value: Any) -> None:
    """Set dotted ``key`` (``table.key`` or ``obstacles.<i>.key``) in ``doc``; ``ConfigError``
    naming it if the path does not exist in the base scenario."""
    parts = key.split(".")
    node: Any = doc
    for i, part in enumerate(parts[:-1]):
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise ConfigError(
                    f"study key {key!r}: {'.'.join(parts[: i + 1])} is not in the base"
                )
            node = node[int(part)]
        elif isinstance(node, dict) and part in node:
            node = node[part]
        else:
            raise ConfigError(
                f"study key {key!r}: table {'.'.join(parts[: i + 1])!r} is not in the base scenario"
            )
    if not isinstance(node, dict):
        raise ConfigError(f"study key {key!r} does not name a scenario key")
    node[parts[-1]] = value


def load_study(path: str | Path) -> Study:
    """Read and validate a study file; errors name the key."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not TOML: {exc}") from None
    unknown = sorted(set(data) - {"study", "grid", "random", "analysis"})
    if unknown:
        raise ConfigError(f"unknown table [{unknown[0]}] (allowed: study, grid, random, analysis)")
    st = data.get("study")
    if not isinstance(st, dict):
        raise ConfigError("[study] is missing")
    extra = sorted(set(st) - {"name", "base", "seed", "runs"})
    if extra:
        raise ConfigError(f"unknown key study.{extra[0]} (allowed: name, base, seed, runs)")
    name = st.get("name")
    if not isinstance(name, str) or not name:
        raise ConfigError(f"study.name must be a non-empty string, got {name!r}")
    for key, default in (("seed", 0), ("runs", 1)):
        value = st.get(key, default)
        if (
            isinstance(value, bool)
            or not isinstance(value, int)
            or value < (0 if key == "seed" else 1)
        ):
            raise ConfigError(
                f"study.{key} must be an integer >= {0 if key == 'seed' else 1}, got {value!r}"
            )
    base_rel = st.get("base")
    if not isinstance(base_rel, str):
        raise ConfigError("study.base must be the path of a scenario file")
    base_path = (path.parent / base_rel).resolve()
    if not base_path.is_file():
        raise ConfigError(f"study.base: no file {base_path}")
    base = tomllib.loads(base_path.read_text(encoding="utf-8"))
    grid = data.get("grid", {})
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ConfigError(f"grid.{key} must be a non-empty list of values")
    random = data.get("random", {})
    for key, spec in random.items():
        if not isinstance(spec, dict) or spec.get("dist") not in DISTRIBUTIONS:
            raise ConfigError(f"random.{key}.dist must be one of {DISTRIBUTIONS}")
        need = NEEDS[spec["dist"]]
        for needed in need:
            if needed not in spec:
                raise ConfigError(f"random.{key}.{needed} is missing for dist = {spec['dist']!r}")
        if spec["dist"] == "loguniform" and not 0 < spec["low"] < spec["high"]:
            raise ConfigError(f"random.{key}: loguniform needs 0 < low < high")
        size = spec.get("size", 1)
        if isinstance(size, bool) or not isinstance(size, int) or size < 1:
            raise ConfigError(f"random.{key}.size must be an integer >= 1, got {size!r}")
    analysis = analysis_config(data.get("analysis", {}), [*grid, *random])  # names analysis.*
    study = Study(name, path, base, base_path.parent, int(st.get("seed", 0)),
                  int(st.get("runs", 1)) if random else 1, grid, random, analysis)  # fmt: skip
    for key in [*grid, *random]:  # every key names something in the base scenario
        set_key(copy.deepcopy(base), key, 0)
    return study


def run_one(study: Study, index: int) -> dict[str, Any]:
    """Run ``index``: its row (varied keys, scalar summary keys, ``error``)."""
    from sensorless.report.summary import summarize
    from sensorless.sim.runner import build_model, run
    from sensorless.sim.scenario import scenario_from_dict

    row: dict[str, Any] = {
        "run": index,
        **{f"param.{k}": v for k, v in study.parameters(index).items()},
    }
    t0 = time.perf_counter()
    try:
        sc = scenario_from_dict(study.document(index), study.base_dir)
        res = run(sc)
        summary = summarize(sc, res, build_model(sc))
    except Exception as exc:
        row["error"] = f"{type(exc).__name__}: {exc}"[:500]
        row["wall_s"] = time.perf_counter() - t0
        return row
    # the latch levels [N·m]: the contact thresholds times the collision factor
    row["detection_threshold_nm"] = [
        sc.detection.collision_factor * v for v in sc.detection.thresholds
    ]
    for key, value in summary.items():
        if _scalar(value) or (isinstance(value, list) and all(map(_number, value))):
            row[key] = value  # lists of numbers: per joint, per axis, per threshold scale
    row["error"] = None
    row["wall_s"] = time.perf_counter() - t0
    return row


def _scalar(value: Any) -> bool:
    return isinstance(value, bool | int | float | str) or value is None


def _number(value: Any) -> bool:
    return (isinstance(value, int | float) and not isinstance(value, bool)) or value is None


def _task(args: tuple[Study, int]) -> dict[str, Any]:
    return run_one(*args)


def missing(study: Study, out: Path) -> list[int]:
    """Runs of ``study`` without a result file in ``out/runs``."""
    done = {int(p.stem) for p in (out / "runs").glob("*.json") if p.stem.isdigit()}
    return [i for i in range(study.size) if i not in done]


def _write_row(out: Path, row: dict[str, Any]) -> None:
    final = out / "runs" / f"{row['run']:06d}.json"
    tmp = final.with_name(final.name + ".partial")
    tmp.write_text(json.dumps(row, default=float), encoding="utf-8")
    os.replace(tmp, final)


def execute(
    study: Study,
    out: Path,
    workers: int | None = None,
    progress: bool = True,
    scheduler: str | None = None,
) -> Path:
    """Run what is missing of ``study`` into ``out`` — with ``workers`` local processes
    (default: all cores), or, given a ``scheduler`` address (``tcp://HOST:PORT``), as tasks
    of that Dask distributed cluster — then gather ``out/results.parquet``; its path."""
    (out / "runs").mkdir(parents=True, exist_ok=True)
    todo = missing(study, out)
    t0, done, failed = time.perf_counter(), 0, 0
    gathered = t0

    def finished(row: dict[str, Any]) -> None:
        nonlocal done, failed, gathered
        _write_row(out, row)
        done += 1
        failed += row["error"] is not None
        if time.perf_counter() - gathered > GATHER_EVERY:  # the table so far, for a reader
            gather(out)
            gathered = time.perf_counter()
        if progress:
            eta = (len(todo) - done) / (done / (time.perf_counter() - t0))
            print(f"\r{done}/{len(todo)} runs, {failed} failed, ETA {eta:6.1f} s",
                  end="", file=sys.stderr, flush=True)  # fmt: skip

    if todo and scheduler is not None:
        from distributed import Client, as_completed

        with Client(scheduler, timeout="30s") as client:
            futures = client.map(run_one, [study] * len(todo), todo, pure=False)
            for future in as_completed(futures):
                finished(future.result())
    elif todo:
        with ProcessPoolExecutor(workers or os.cpu_count() or 1) as pool:
            pending = {pool.submit(_task, (study, i)) for i in todo}
            while pending:
                ready, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in ready:
                    finished(fut.result())
    if todo and progress:
        print(file=sys.stderr)
    return gather(out)


def report(study: Study, out: Path) -> Path:
    """``out/report.html`` (with its figures and ``report.json``) from ``out/results.parquet``
    (:mod:`sensorless.report.study`); its path."""
    from sensorless.report.study import report_study

    varied = [*study.grid, *study.random]
    return report_study(
        out / "results.parquet", study.analysis, varied, list(study.grid), study.name
    )


def rows(out: Path) -> Iterator[dict[str, Any]]:
    """Every run's row in ``out/runs``, in run order."""
    for p in sorted((out / "runs").glob("*.json")):
        yield json.loads(p.read_text(encoding="utf-8"))


def gather(out: Path) -> Path:
    """``out/results.parquet`` from the run files (one row per run); its path."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    every = list(rows(out))
    keys = list(dict.fromkeys(k for row in every for k in row))  # every row's keys, in order
    # by column, over every row: from_pylist would take the columns of the first row only
    table = pa.Table.from_pydict({k: [row.get(k) for row in every] for k in keys})
    final = out / "results.parquet"
    tmp = final.with_name(final.name + ".partial")
    pq.write_table(table, tmp)
    os.replace(tmp, final)
    return final
