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

    [analysis]          # optional: how the report groups (sensorless.report.study_tables)
    roc_by = ["observer.K"]          # one ROC curve per value of these varied keys
    false_alarm_by = ["plant.payload.mass"]   # false-alarm rate against these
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

A study is checked whole before any run starts: every run's scenario document must validate
(a typo in a key, a value of the wrong type, a per-joint list of the wrong length is refused
with the runs it breaks), and every distribution must be one that can be drawn. What only a run
can find out (a drawn hit the arm cannot reach, a diverged simulation) is an error row; the
command then exits non-zero, saying how many failed and why, unless ``study.allow_failed``
(a share of the runs, default 0) tolerates them. ``DIR/study.json`` records what made the
folder — the study and its base scenario, parsed, with their SHA-256 —, and a resume with
anything else is refused, naming the first key that differs.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import os
import sys
import time
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sensorless import __version__
from sensorless.config import ConfigError, read_toml
from sensorless.report.study_tables import AnalysisConfig, analysis_config

NEEDS = {
    "uniform": ("low", "high"),
    "loguniform": ("low", "high"),
    "normal": ("mean", "std"),
    "integers": ("low", "high"),
    "choice": ("values",),
}  # what each distribution table must give
MANIFEST = "study.json"  # what made a study folder (module docstring)
MAX_RUNS = 1_000_000  # runs of one study (each is validated before the first starts)
DISTRIBUTIONS = tuple(NEEDS)
GATHER_EVERY = 30.0  # s: results.parquet is rewritten (whole) this often while a study runs


@dataclass(frozen=True)
class Study:
    """A validated study file: ``base`` scenario document and its file, what varies."""

    name: str
    path: Path
    base: dict[str, Any]
    base_path: Path
    seed: int
    runs: int
    grid: dict[str, list[Any]]
    random: dict[str, dict[str, Any]]
    analysis: AnalysisConfig = field(default_factory=AnalysisConfig)
    allow_failed: float = 0.0
    """The share of runs that may fail (an error row) with the study still a success."""
    source: dict[str, Any] = field(default_factory=dict, compare=False)
    """The parsed study file, as :data:`MANIFEST` records it."""

    @property
    def base_dir(self) -> Path:
        """The folder the base scenario's paths resolve against."""
        return self.base_path.parent

    @property
    def size(self) -> int:
        """Number of runs: grid points × draws."""
        return math.prod(len(v) for v in self.grid.values()) * self.runs

    def parameters(self, index: int) -> dict[str, Any]:
        """The varied keys of run ``index`` (grid point, then the run's own draws)."""
        if not 0 <= index < self.size:
            raise IndexError(f"run {index} is not in 0..{self.size - 1}")
        point, rest = [], index // self.runs  # the grid point, in itertools.product's order
        for values in reversed(list(self.grid.values())):  # the last key varies fastest
            rest, k = divmod(rest, len(values))
            point.append(values[k])
        params = dict(zip(self.grid, reversed(point), strict=True))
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
    naming it if the path does not exist in the base scenario, or if it names a table."""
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
    old = node.get(parts[-1])
    if isinstance(old, dict) and not isinstance(value, dict):
        raise ConfigError(
            f"study key {key!r} names a table of the scenario, not a key: give table.key"
            f" (e.g. {key}.{next(iter(old), 'key')})"
        )
    tables = isinstance(old, list) and old and all(isinstance(o, dict) for o in old)
    if tables and not (isinstance(value, list) and all(isinstance(v, dict) for v in value)):
        raise ConfigError(f"study key {key!r} names an array of tables: give {key}.<i>.key")
    node[parts[-1]] = value


def _finite(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def check_distribution(key: str, spec: Any) -> None:
    """A ``[random]`` entry that can be drawn: known ``dist``, its numbers, ``low < high``,
    ``std >= 0``, no other key; ``ConfigError`` naming ``random.<key>.<field>``."""
    where = f"random.{key}"
    if not isinstance(spec, dict) or spec.get("dist") not in DISTRIBUTIONS:
        got = spec.get("dist") if isinstance(spec, dict) else spec
        raise ConfigError(f"{where}.dist must be one of {DISTRIBUTIONS}, got {got!r}")
    dist = spec["dist"]
    extra = sorted(set(spec) - {"dist", "size", *NEEDS[dist]})
    if extra:
        raise ConfigError(
            f"unknown key {where}.{extra[0]} for dist = {dist!r} (allowed: dist, size,"
            f" {', '.join(NEEDS[dist])})"
        )
    for needed in NEEDS[dist]:
        if needed not in spec:
            raise ConfigError(f"{where}.{needed} is missing for dist = {dist!r}")
    if dist == "choice":
        values = spec["values"]
        if not isinstance(values, list) or not values:
            raise ConfigError(f"{where}.values must be a non-empty list, got {values!r}")
    else:
        for name in NEEDS[dist]:
            value = spec[name]
            integer = dist == "integers"
            if not _finite(value) or (integer and not isinstance(value, int)):
                kind = "an integer" if integer else "a finite number"
                raise ConfigError(f"{where}.{name} must be {kind}, got {value!r}")
        if dist in ("uniform", "loguniform", "integers") and not spec["low"] < spec["high"]:
            high = "high (exclusive)" if dist == "integers" else "high"
            raise ConfigError(
                f"{where}: dist = {dist!r} needs low < {high}, got low = {spec['low']!r},"
                f" high = {spec['high']!r}"
            )
        if dist == "loguniform" and not spec["low"] > 0:
            raise ConfigError(f"{where}: loguniform needs 0 < low < high, got low = {spec['low']}")
        if dist == "normal" and not spec["std"] >= 0:
            raise ConfigError(f"{where}.std must be >= 0, got {spec['std']!r}")
    size = spec.get("size", 1)
    if isinstance(size, bool) or not isinstance(size, int) or size < 1:
        raise ConfigError(f"{where}.size must be an integer >= 1, got {size!r}")


def load_study(path: str | Path) -> Study:
    """Read and validate a study file, and every run's scenario document; errors name the
    key (and, for a document, the runs it breaks) before any run starts."""
    path = Path(path)
    data = read_toml(path)
    unknown = sorted(set(data) - {"study", "grid", "random", "analysis"})
    if unknown:
        raise ConfigError(f"unknown table [{unknown[0]}] (allowed: study, grid, random, analysis)")
    st = data.get("study")
    if not isinstance(st, dict):
        raise ConfigError("[study] is missing")
    extra = sorted(set(st) - {"name", "base", "seed", "runs", "allow_failed"})
    if extra:
        raise ConfigError(
            f"unknown key study.{extra[0]} (allowed: name, base, seed, runs, allow_failed)"
        )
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
    allow = st.get("allow_failed", 0.0)
    if not _finite(allow) or not 0 <= allow < 1:
        raise ConfigError(
            f"study.allow_failed must be a share of the runs in [0, 1), got {allow!r}"
        )
    base_rel = st.get("base")
    if not isinstance(base_rel, str):
        raise ConfigError("study.base must be the path of a scenario file")
    try:
        base_path = (path.parent / base_rel).resolve()
    except (OSError, RuntimeError) as exc:  # a symbolic-link loop
        raise ConfigError(f"study.base {base_rel!r}: cannot be resolved: {exc}") from None
    if not base_path.is_file():
        raise ConfigError(f"study.base: no file {base_path}")
    base = read_toml(base_path)
    grid = data.get("grid", {})
    random = data.get("random", {})
    for table, value in (("grid", grid), ("random", random)):
        if not isinstance(value, dict):
            raise ConfigError(f"{table} must be a table of dotted scenario keys, got {value!r}")
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ConfigError(f"grid.{key} must be a non-empty list of values")
    for key, spec in random.items():
        check_distribution(key, spec)
    both = sorted(set(grid) & set(random))
    if both:
        raise ConfigError(f"{both[0]} is in [grid] and in [random]: vary it in one")
    size = math.prod(len(v) for v in grid.values()) * (int(st.get("runs", 1)) if random else 1)
    if size > MAX_RUNS:
        raise ConfigError(
            f"the study has {size:.3g} runs (grid points × study.runs); at most {MAX_RUNS:,}:"
            " split it into studies"
        )
    analysis = analysis_config(data.get("analysis", {}), [*grid, *random])  # names analysis.*
    study = Study(name, path, base, base_path, int(st.get("seed", 0)),
                  int(st.get("runs", 1)) if random else 1, grid, random, analysis,
                  float(allow), data)  # fmt: skip
    if "name" in grid or "name" in random:
        raise ConfigError(
            "study key 'name': each run is named by the study (<study.name>_<run>): it cannot vary"
        )
    for key in [*grid, *random]:  # every key names something in the base scenario
        set_key(copy.deepcopy(base), key, 0 if key in random else grid[key][0])
    check_runs(study)
    return study


def check_runs(study: Study) -> None:
    """Every run's scenario document must validate (the tables, not the hit placement nor
    the run: those are the run's to find); ``ConfigError`` naming the first reason, how many
    runs it breaks and the varied keys it names, so that nothing runs of a study that cannot."""
    from sensorless.sim.scenario import scenario_from_dict

    try:
        scenario_from_dict(study.base, study.base_dir, place_hit=False)
    except ConfigError as exc:
        raise ConfigError(f"study.base {study.base_path}: {exc}") from None
    broken: dict[str, list[int]] = {}
    for index in range(study.size):
        try:
            scenario_from_dict(study.document(index), study.base_dir, place_hit=False)
        except ConfigError as exc:
            broken.setdefault(str(exc), []).append(index)
    if not broken:
        return
    reason, runs = max(broken.items(), key=lambda kv: len(kv[1]))
    failing = sum(len(v) for v in broken.values())
    params = study.parameters(runs[0])
    named = [k for k in params if k in reason or k.rsplit(".", 1)[-1] in reason] or list(params)
    values = ", ".join(f"{k} = {params[k]!r}" for k in named)
    raise ConfigError(
        f"{failing} of {study.size} runs cannot be built, so none was run; {len(runs)} of them"
        f" (first: run {runs[0]}, {values}): {reason}"
        + (f"; and {len(broken) - 1} other reason(s)" if len(broken) > 1 else "")
    )


def _digest(doc: Any) -> str:
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()


def manifest(study: Study) -> dict[str, Any]:
    """What :data:`MANIFEST` records of a study: its file and base scenario, parsed, and
    their SHA-256 (of sorted JSON: a comment or a reordering is no change)."""
    return {
        "name": study.name,
        "runs": study.size,
        "study_sha256": _digest(study.source),
        "base_sha256": _digest(study.base),
        "study": study.source,
        "base": study.base,
        "sensorless": __version__,
    }


def _first_difference(here: Any, there: Any, where: str = "") -> str:
    """The first dotted key whose value differs between two parsed documents."""
    if isinstance(here, dict) and isinstance(there, dict):
        for key in sorted(set(here) | set(there), key=str):
            sub = f"{where}.{key}" if where else str(key)
            if key not in here or key not in there:
                return f"{sub} is {'absent' if key not in here else repr(here[key])} here and" \
                    f" {'absent' if key not in there else repr(there[key])} there"  # fmt: skip
            if _digest(here[key]) != _digest(there[key]):
                return _first_difference(here[key], there[key], sub)
    return f"{where or 'the document'} = {here!r} here, {there!r} there"


def check_folder(study: Study, out: Path, warn: bool = True) -> list[int]:
    """Check a study folder before running into it; the runs to (re)do.

    A folder with runs must have been made by this very study (:data:`MANIFEST`); every run
    file must be one of its runs, with its parameters. A run file that is not a run record
    (emptied, cut short) is run again. ``ConfigError`` naming the difference otherwise."""
    if not out.is_dir():
        return list(range(study.size))
    record = out / MANIFEST
    files = sorted((out / "runs").glob("*.json")) if (out / "runs").is_dir() else []
    if not record.is_file():
        if files:
            raise ConfigError(
                f"--out {out}: holds runs/ but no {MANIFEST}, so which study made its runs is"
                " unknown: give a new folder"
            )
        return list(range(study.size))
    try:
        made = json.loads(record.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ConfigError(
            f"--out {out}: {MANIFEST} is damaged ({exc}): give a new folder"
        ) from None
    mine = manifest(study)
    for part, label in (("study", "the study file"), ("base", "the base scenario")):
        if not isinstance(made, dict) or made.get(f"{part}_sha256") != mine[f"{part}_sha256"]:
            there = made.get(part) if isinstance(made, dict) else None
            raise ConfigError(
                f"--out {out}: was made by another study ({label} differs:"
                f" {_first_difference(mine[part], there)}): give a new folder, or the study"
                " that made it"
            )
    todo = set(range(study.size))
    for p in files:
        try:
            row = json.loads(p.read_text(encoding="utf-8"))
            index = int(row["run"])
        except (OSError, ValueError, KeyError, TypeError):
            if warn:
                print(f"sensorless: warning: {p}: not a run record (emptied or cut short): it"
                      " is run again", file=sys.stderr)  # fmt: skip
            continue
        if p.stem != f"{index:06d}" or index not in todo:
            raise ConfigError(
                f"--out {out}: {p.name} is not a run of this study ({study.size} runs)"
            )
        expected = {f"param.{k}": v for k, v in study.parameters(index).items()}
        if {k: row.get(k) for k in expected} != expected:
            raise ConfigError(
                f"--out {out}: {p.name} holds other parameters than run {index} of this study:"
                " give a new folder"
            )
        todo.discard(index)
    return sorted(todo)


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


def _write_row(out: Path, row: dict[str, Any]) -> None:
    final = out / "runs" / f"{row['run']:06d}.json"
    tmp = final.with_name(final.name + ".partial")
    tmp.write_text(json.dumps(row, default=float), encoding="utf-8")
    os.replace(tmp, final)


def _write_manifest(study: Study, out: Path) -> None:
    final = out / MANIFEST
    tmp = final.with_name(final.name + ".partial")
    tmp.write_text(json.dumps(manifest(study), indent=1, default=str), encoding="utf-8")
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
    of that Dask distributed cluster — then gather ``out/results.parquet``; its path. A
    folder this call created is removed again if it fails before the first run ends."""
    todo = check_folder(study, out)
    created = not out.exists()
    try:
        if todo and scheduler is not None:
            from distributed import Client

            try:
                client = Client(scheduler, timeout="30s")
            except (OSError, TimeoutError, ValueError) as exc:
                raise ConfigError(f"--scheduler {scheduler}: cannot connect: {exc}") from None
            with client:
                _prepare(study, out)
                _run_cluster(study, out, todo, client, progress)
        else:
            _prepare(study, out)
            if todo:
                _run_local(study, out, todo, workers, progress)
    except BaseException:
        if created and out.is_dir() and not any((out / "runs").glob("*.json")):
            import shutil

            shutil.rmtree(out, ignore_errors=True)
        raise
    return gather(out, study)


def _prepare(study: Study, out: Path) -> None:
    (out / "runs").mkdir(parents=True, exist_ok=True)
    for half in (out / "runs").glob("*.partial"):  # a row a killed study was writing
        half.unlink(missing_ok=True)
    if not (out / MANIFEST).is_file():
        _write_manifest(study, out)


class _Progress:
    """Writes each finished row, rewrites the table every :data:`GATHER_EVERY` s, prints."""

    def __init__(self, study: Study, out: Path, total: int, show: bool) -> None:
        self.study, self.out, self.total, self.show = study, out, total, show
        self.t0 = self.gathered = time.perf_counter()
        self.done = self.failed = 0

    def __call__(self, row: dict[str, Any]) -> None:
        _write_row(self.out, row)
        self.done += 1
        self.failed += row["error"] is not None
        if time.perf_counter() - self.gathered > GATHER_EVERY:  # the table so far, for a reader
            gather(self.out, self.study)
            self.gathered = time.perf_counter()
        if self.show:
            eta = (self.total - self.done) / (self.done / (time.perf_counter() - self.t0))
            print(f"\r{self.done}/{self.total} runs, {self.failed} failed, ETA {eta:6.1f} s",
                  end="", file=sys.stderr, flush=True)  # fmt: skip
            if self.done == self.total:
                print(file=sys.stderr)


def _run_cluster(study: Study, out: Path, todo: list[int], client: Any, show: bool) -> None:
    from distributed import as_completed

    finished = _Progress(study, out, len(todo), show)
    futures = client.map(run_one, [study] * len(todo), todo, pure=False)
    for future in as_completed(futures):
        finished(future.result())


def _run_local(study: Study, out: Path, todo: list[int], workers: int | None, show: bool) -> None:
    finished = _Progress(study, out, len(todo), show)
    if workers == 1:  # in this process: the same rows, without a pool to start
        for i in todo:
            finished(run_one(study, i))
        return
    with ProcessPoolExecutor(workers or os.cpu_count() or 1) as pool:
        pending = {pool.submit(_task, (study, i)) for i in todo}
        while pending:
            ready, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in ready:
                finished(fut.result())


def failures(out: Path) -> tuple[int, int, dict[str, list[tuple[int, str]]]]:
    """Of the rows in ``out/runs``: how many, how many failed, and the failed runs with their
    errors by reason (the error with its numbers masked, so that one cause is one reason)."""
    import re

    total = 0
    by: dict[str, list[tuple[int, str]]] = {}
    for row in rows(out):
        total += 1
        if row.get("error"):
            reason = re.sub(r"-?\d+(\.\d+)?(e[-+]?\d+)?", "#", str(row["error"]))
            by.setdefault(reason, []).append((int(row["run"]), str(row["error"])))
    return total, sum(len(v) for v in by.values()), by


def report(study: Study, out: Path) -> Path:
    """``out/report.html`` (with its figures and ``report.json``) from ``out/results.parquet``
    (:mod:`sensorless.report.study_tables`); its path."""
    from sensorless.report.study_page import report_study

    varied = [*study.grid, *study.random]
    return report_study(
        out / "results.parquet", study.analysis, varied, list(study.grid), study.name
    )


def rows(out: Path) -> Iterator[dict[str, Any]]:
    """Every run's row in ``out/runs``, in run order."""
    for p in sorted((out / "runs").glob("*.json")):
        try:
            yield json.loads(p.read_text(encoding="utf-8"))
        except ValueError:  # emptied or cut short: not a row (check_folder runs it again)
            continue


def gather(out: Path, study: Study | None = None) -> Path:
    """``out/results.parquet`` from the run files (one row per run; of ``study``'s runs only,
    if given); its path."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    every = [r for r in rows(out) if study is None or 0 <= r.get("run", -1) < study.size]
    keys = list(dict.fromkeys(k for row in every for k in row))  # every row's keys, in order
    # by column, over every row: from_pylist would take the columns of the first row only
    table = pa.Table.from_pydict({k: [row.get(k) for row in every] for k in keys})
    final = out / "results.parquet"
    tmp = final.with_name(final.name + ".partial")
    pq.write_table(table, tmp)
    os.replace(tmp, final)
    return final
