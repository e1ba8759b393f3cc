"""After detection: every reaction strategy against a transient hit and a clamping hit of
the Panda's link 7, at link speeds of 0.25, 0.5 and 1.0 m/s, in MuJoCo.

* transient — a free-standing compliant object: a 0.5 kg sphere on a 1 kN/m, 20 N·s/m
  mount (it is pushed away and comes back);
* clamping — a hand on a table: a sphere of 0.1 m radius (wide enough that the link does not
  slide off it, small enough that link 7 is still the first link it meets; it touches link
  7 8–35 ms before the generated hit) touching the same point, on a 75 kN/m mount
  (ISO/TS 15066's effective spring constant of the hand, 75 N/mm) with 116 N·s/m
  (ζ ≈ 0.3) anchored to the world: the link squeezes it and cannot push it away.

Each hit is a scenario of `sensorless scenario new` (the point of link 7 that moves fastest
along its outward normal meets the sphere at the asked speed), written to
``scenarios/reactions/{case}_{speed}.toml`` by ``scenarios/reactions/generate.py`` (any arm
and link: :func:`scenario_texts`), and run with each strategy of
``sensorless.core.reactions`` (``on_collision``) for 1.5 s after the onset. Writes
``DIR/table.csv``, ``DIR/table.md`` and ``DIR/contact_force.png`` (one panel per strategy,
with the ISO/TS 15066 hand limits). Run from the repository root (about 25 s on 2 cores):

    .venv/bin/python studies/reactions.py [DIR] [WORKERS]     # DIR: out/reactions
"""

from __future__ import annotations

import csv
import functools
import re
import tomllib
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from sensorless.core.reactions import REACTIONS
from sensorless.report.outcomes import ISO_TS_15066_HAND_N
from sensorless.report.summary import summarize
from sensorless.sim.generate import new_scenario
from sensorless.sim.runner import build_model, effort_limits, run
from sensorless.sim.scenario import scenario_from_dict

ROOT = Path(__file__).resolve().parents[3]  # the repository (scenarios/panda/panda_hybrid)
ARM = "example-robot-data:panda_description/urdf/panda_collision.urdf"
LINK = "panda_link7"
SPEEDS = (0.25, 0.5, 1.0)
CASES = {
    "transient": {"stiffness": 1000.0, "damping": 20.0, "mass": 0.5},
    "clamping": {"stiffness": 75000.0, "damping": 116.0, "mass": 0.5, "radius": 0.1},
}
CASE_NOTES = {
    "transient": "a free-standing compliant object: 0.5 kg on a 1 kN/m mount",
    "clamping": "a hand on a table: 75 kN/m (ISO/TS 15066 hand), 0.1 m radius, anchored",
}
AFTER_ONSET = 1.5  # s simulated after the contact onset
Y_MAX = 320.0  # N, the figure's force axis: the ISO/TS 15066 values and every reaction
# the paper's reaction needs the supervisor and the hybrid task (scenarios/panda/panda_hybrid)
STRATEGIES = (*REACTIONS, "hybrid")  # "hybrid": the paper's — stop2, then the hybrid phase
HYBRID_SCENARIO = ROOT / "scenarios" / "panda" / "panda_hybrid.toml"


@functools.lru_cache(maxsize=1)
def hybrid_tables() -> dict[str, Any]:
    """The ``[supervisor]`` and ``[hybrid]`` of :data:`HYBRID_SCENARIO`, read when a run
    needs them (not at import: an installed package has no repository beside it)."""
    return tomllib.loads(HYBRID_SCENARIO.read_text(encoding="utf-8"))


KEYS = (
    "first_peak_n", "peak_contact_force_n", "clamp_force_n", "impulse_ns",
    "contact_duration_s", "time_to_stop_s", "retraction_m", "detection_delay_s",
    "max_abs_tau_nm", "saturated_s", "switch_s", "f_mean", "f_error_rel", "true_link",
    "velocity_limit_ratio",
)  # fmt: skip


SCENARIOS = ROOT / "scenarios" / "reactions"


def scenario_texts(
    arm: str = ARM, link: str = LINK, speeds: tuple[float, ...] = SPEEDS
) -> dict[str, str]:
    """The study's scenario files, ``{file name: TOML text}``: for each speed, the hit of
    `sensorless scenario new` and its two cases (module docstring), ``on_collision`` set to
    ``torque_reflex`` (the study varies it), run for ``AFTER_ONSET`` after the onset."""
    out = {}
    for speed in speeds:
        gen = new_scenario(arm, ROOT, link=link, speed=speed, seed=0, written_to=SCENARIOS)
        doc = tomllib.loads(gen.text)
        onset, point = _first_touch(doc)
        head = gen.text[: gen.text.index("[[obstacles]]")]
        head = re.sub(r"(?m)^duration = .*$",
                      f"duration = {onset + AFTER_ONSET:.3f}   # s; {AFTER_ONSET} s after the"
                      f" contact onset at {onset:.3f} s", head)  # fmt: skip
        head = re.sub(r"(?m)^on_collision = .*$",
                      'on_collision = "torque_reflex"   # any of sensorless.core.reactions'
                      ".REACTIONS (studies/reactions.py runs each)", head)  # fmt: skip
        for case in CASES:
            sphere = obstacle(doc, case, point)
            name = f"{case}_{speed:.2f}"
            text = re.sub(r'(?m)^name = ".*"$', f'name = "reactions_{name}"', head)
            out[f"{name}.toml"] = (
                f"# The reactions study's {case} hit at {speed} m/s (scenarios/reactions/"
                "generate.py;\n# sensorless.report.reactions).\n"
                + text
                + "[[obstacles]]\n"
                + f'type = "sphere"   # {CASE_NOTES[case]}\n'
                + f"center = [{', '.join(f'{c:.6f}' for c in sphere['center'])}]   # m; it"
                " touches the generated hit point\n"
                + f"radius = {sphere['radius']}\n"
                + f"stiffness = {sphere['stiffness']}   # N/m\n"
                + f"damping = {sphere['damping']}   # N·s/m\n"
                + f"mass = {sphere['mass']}   # kg\n"
            )
    return out


def obstacle(doc: dict[str, Any], case: str, point: np.ndarray,
             cases: dict[str, dict[str, float]] | None = None) -> dict[str, Any]:  # fmt: skip
    """The sphere of ``case`` (of ``cases``, default :data:`CASES`) touching the link at
    ``point`` (3,) [m], where the generated sphere of ``doc`` does."""
    sphere = {**doc["obstacles"][0], **(cases or CASES)[case]}
    small = np.array(doc["obstacles"][0]["center"])
    u = (small - point) / np.linalg.norm(small - point)  # from the link into the sphere
    gap = np.linalg.norm(small - point) - doc["obstacles"][0]["radius"]
    sphere["center"] = (point + u * (sphere["radius"] + gap)).tolist()
    return sphere


def with_reaction(doc: dict[str, Any], reaction: str) -> dict[str, Any]:
    """``doc`` with the strategy ``reaction`` (:data:`STRATEGIES`): ``on_collision =
    reaction``, or, for the paper's ``hybrid``, ``stop2`` then the supervisor and hybrid task
    of scenarios/panda/panda_hybrid.toml."""
    d = {k: (dict(v) if isinstance(v, dict) else v) for k, v in doc.items()}
    on_collision = "stop2" if reaction == "hybrid" else reaction
    d["free_motion"] = {**doc["free_motion"], "on_collision": on_collision}
    if reaction == "hybrid":
        d["supervisor"] = dict(hybrid_tables()["supervisor"])
        hybrid = dict(hybrid_tables()["hybrid"])
        hybrid["r_min"] = min(min(d["detection"]["thresholds"]), hybrid["r_min"])
        d["hybrid"] = hybrid
        d["report"] = {"settle_after_switch": 0.5}
    return d


def variant(
    doc: dict[str, Any],
    case: str,
    reaction: str,
    point: np.ndarray,
    cases: dict[str, dict[str, float]] | None = None,
) -> dict[str, Any]:
    """``doc`` with the obstacle of ``case`` at ``point`` and the strategy ``reaction``."""
    d = with_reaction(doc, reaction)
    d["obstacles"] = [obstacle(doc, case, point, cases)]
    return d


def one(task: tuple[float, str, str, dict[str, Any]]) -> dict[str, Any]:
    speed, case, reaction, doc = task
    sc = scenario_from_dict(doc, ROOT)
    res = run(sc)
    s = summarize(sc, res, build_model(sc))
    L = res.log
    force = np.linalg.norm(L.contact_force, axis=1)
    row = {"reaction": reaction, "case": case, "speed_m_s": speed}
    row |= {k: s.get(k) for k in KEYS}
    row["finite"] = bool(np.all(np.isfinite(L.tau)) and np.all(np.isfinite(L.q)))
    row["warnings"] = " ".join(w["code"] for w in s.get("warnings", []))
    return {"row": row, "t": L.t - (s.get("contact_onset_s") or 0.0), "force": force}


def tasks(folder: Path = SCENARIOS) -> list[tuple[float, str, str, dict[str, Any]]]:
    """Every scenario file of ``folder`` (``{case}_{speed}.toml``) with every strategy."""
    out = []
    for path in sorted(folder.glob("*.toml")):
        case, speed = path.stem.rsplit("_", 1)
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
        for reaction in STRATEGIES:
            out.append((float(speed), case, reaction, with_reaction(doc, reaction)))
    if not out:
        raise FileNotFoundError(f"no scenario files in {folder}")
    return out


def _first_touch(doc: dict[str, Any]) -> tuple[float, np.ndarray]:
    """Onset [s] and world point (3,) [m] of the generated hit (its run, up to the onset)."""
    res = run(scenario_from_dict(doc, ROOT))
    touching = np.flatnonzero(res.log.contact_link > 0)
    if not touching.size:
        raise RuntimeError(f"the generated hit of {doc['name']} touches nothing")
    k = int(touching[0])
    return float(res.log.t[k]), res.log.contact_point[k]


def markdown(rows: list[dict[str, Any]]) -> str:
    """The table: one line per strategy × case × speed."""
    head = ["reaction", "case", "speed [m/s]", "first peak [N]", "peak [N]", "clamp [N]",
            "impulse [N·s]", "contact [s]", "stop [s]", "retraction [mm]"]  # fmt: skip
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]

    def fmt(v: Any, scale: float = 1.0, digits: int = 1) -> str:
        return "–" if v is None else f"{v * scale:.{digits}f}"

    for r in rows:
        lines.append(
            f"| {r['reaction']} | {r['case']} | {r['speed_m_s']} | {fmt(r['first_peak_n'])}"
            f" | {fmt(r['peak_contact_force_n'])} | {fmt(r['clamp_force_n'])}"
            f" | {fmt(r['impulse_ns'], digits=2)} | {fmt(r['contact_duration_s'], digits=2)}"
            f" | {fmt(r['time_to_stop_s'], digits=2)} | {fmt(r['retraction_m'], 1e3)} |"
        )
    return "\n".join(lines) + "\n"


def figure(results: list[dict[str, Any]], path: Path) -> None:
    """Contact force over time, one panel per strategy, with the ISO/TS 15066 hand values."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13, 10))
    axes = fig.subplots(3, 3, sharex=True, sharey=True)
    colors = dict(zip(SPEEDS, ("tab:blue", "tab:orange", "tab:red"), strict=True))
    for ax, reaction in zip(axes.flat, STRATEGIES, strict=True):
        for res in results:
            row = res["row"]
            if row["reaction"] != reaction:
                continue
            style = "-" if row["case"] == "clamping" else "--"
            ax.plot(res["t"], res["force"], style, color=colors[row["speed_m_s"]], lw=1,
                    label=f"{row['case']} {row['speed_m_s']} m/s")  # fmt: skip
        for key, value in ISO_TS_15066_HAND_N.items():
            ax.axhline(value, color="k", lw=0.6, ls=":" if key == "transient" else "-.")
        top = max((float(r["force"].max()) for r in results if r["row"]["reaction"] == reaction),
                  default=0.0)  # fmt: skip
        ax.set_title(reaction + (f" (peaks to {top:.0f} N, cut)" if top > Y_MAX else ""))
        ax.set_xlim(-0.05, AFTER_ONSET)
        ax.set_ylim(0.0, Y_MAX)
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time after contact onset [s]")
    for ax in axes[:, 0]:
        ax.set_ylabel("contact force [N]")
    axes.flat[0].legend(fontsize=7)
    fig.suptitle("Panda link 7: contact force per reaction (ISO/TS 15066 hand: 140 N quasi-"
                 "static -., 280 N transient :)")  # fmt: skip
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def study(out: Path, workers: int = 2, folder: Path = SCENARIOS) -> list[dict[str, Any]]:
    """Run every scenario of ``folder`` with every strategy and write the table and the
    figure into ``out``; the rows (ordered by speed, case, strategy)."""
    out.mkdir(parents=True, exist_ok=True)
    jobs = sorted(tasks(folder), key=lambda j: (j[0], -ord(j[1][0]), STRATEGIES.index(j[2])))
    with ProcessPoolExecutor(workers) as pool:
        results = list(pool.map(one, jobs))
    rows = [r["row"] for r in results]
    with (out / "table.csv").open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    (out / "table.md").write_text(markdown(rows))
    figure(results, out / "contact_force.png")
    return rows


def _random_base(job: tuple[int, int]) -> list[dict[str, Any]]:
    """One drawn hit (link 5, 6 or 7 at 0.25–1 m/s) and ``per_base`` variants of it
    (obstacle stiffness, size, damping; the strategy cycles through every one)."""
    index, per_base = job
    rng = np.random.default_rng(7000 + index)
    link = ("panda_link5", "panda_link6", "panda_link7")[index % 3]
    speed = float(rng.uniform(0.25, 1.0))
    gen = new_scenario(ARM, ROOT, link=link, speed=speed, seed=int(rng.integers(1000)))
    doc = tomllib.loads(gen.text)
    onset, point = _first_touch(doc)
    doc = {**doc, "simulation": {**doc["simulation"], "duration": onset + 1.0}}
    rows = []
    for j in range(per_base):
        reaction = STRATEGIES[(index * per_base + j) % len(STRATEGIES)]
        stiffness = float(10 ** rng.uniform(3.0, np.log10(75000.0)))
        zeta, mass = float(rng.uniform(0.1, 0.5)), 0.5
        obstacle = {
            "stiffness": stiffness,
            "damping": 2.0 * zeta * np.sqrt(stiffness * mass),
            "mass": mass,
            "radius": float(rng.choice([0.05, 0.5])),
        }
        d = variant(doc, "random", reaction, point, {"random": obstacle})
        sc = scenario_from_dict(d, ROOT)
        row: dict[str, Any] = {"link": link, "speed_m_s": round(gen.placement.speed, 3),
                               "reaction": reaction, **obstacle}  # fmt: skip
        try:
            res = run(sc)
        except Exception as exc:  # a diverged run is a row with its error, never lost
            rows.append({**row, "error": f"{type(exc).__name__}: {exc}"[:200]})
            continue
        L = res.log
        limit = effort_limits(sc, build_model(sc))
        latched = np.flatnonzero(L.collision > 0)
        after = slice(int(latched[0]) if latched.size else len(L.t), None)
        row["latched"] = bool(latched.size)
        row["finite"] = bool(np.all(np.isfinite(L.tau_cmd)) and np.all(np.isfinite(L.q)))
        row["command_over_limit_nm"] = float(
            np.max(np.abs(L.tau_cmd[after]) - limit, initial=-np.inf)
        )
        row["applied_over_limit_nm"] = float(np.max(np.abs(L.tau) - limit))
        rows.append(row)
    return rows


def randomized_hits(n_bases: int = 20, per_base: int = 5, workers: int = 2) -> list[dict]:
    """``n_bases · per_base`` randomized hits (link, speed, obstacle, strategy), one row each:
    whether the run stayed finite and how far any command after the latch, and any applied
    torque, went past the effort limits [N·m] (<= 0: within)."""
    with ProcessPoolExecutor(workers) as pool:
        chunks = list(pool.map(_random_base, [(i, per_base) for i in range(n_bases)]))
    return [row for chunk in chunks for row in chunk]
