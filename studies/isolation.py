"""Isolation over randomized hits on stock arms: eq. (8) against isolation by contact
location (every link's surface, :func:`sensorless.core.identification.isolate_by_location`).

Each hit is a scenario of `sensorless scenario new` (a drawn motion, a drawn link among
those carrying collision geometry, 0.5 m/s), simulated in MuJoCo and summarized; the true
link is MuJoCo's. Run from the repository root (about 10 minutes on 2 cores):

    .venv/bin/python studies/isolation.py [HITS_PER_ARM] [WORKERS]
"""

from __future__ import annotations

import sys
import tomllib
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from sensorless.config import ConfigError
from sensorless.report.summary import summarize
from sensorless.robots import example_robot_data_urdf
from sensorless.sim.generate import arm_model, hittable_links, new_scenario
from sensorless.sim.runner import build_model, run
from sensorless.sim.scenario import scenario_from_dict

ARMS = {
    "panda": "panda_description/urdf/panda.urdf",
    "kinova": "kinova_description/robots/kinova.urdf",
    "so100": "so_arm_description/urdf/so100.urdf",
}


def link_names(rel: str) -> list[str]:
    """URDF links carried by a moving joint and with collision geometry."""
    return hittable_links(arm_model(example_robot_data_urdf(rel))[0])


def one(task: tuple[str, str, str, int]) -> dict:
    arm, rel, link, seed = task
    try:
        gen = new_scenario("example-robot-data:" + rel, Path("."), link=link, seed=seed)
    except ConfigError as exc:
        return {"arm": arm, "link": link, "seed": seed, "error": str(exc)[:120]}
    sc = scenario_from_dict(tomllib.loads(gen.text), Path("."))
    s = summarize(sc, run(sc), build_model(sc))
    keys = ("true_link", "isolated_link", "isolated_link_location", "isolated_link_combined",
            "isolation_location_set", "quasi_static_contact", "detection_delay_s",
            "false_alarms")  # fmt: skip
    return {"arm": arm, "link": link, "seed": seed, **{k: s.get(k) for k in keys}}


def uniq(ok: list[dict]) -> str:
    """Best-fit accuracy over the hits whose consistent set is one link (identifiable)."""
    one = [r for r in ok if len(r["isolation_location_set"] or []) == 1]
    right = sum(r["isolated_link_location"] == r["true_link"] for r in one)
    return f"{right}/{len(one)} ({100 * right / max(len(one), 1):.0f} %)"


def main() -> None:
    per_arm = int(sys.argv[1]) if len(sys.argv) > 1 else 35
    workers = int(sys.argv[2]) if len(sys.argv) > 2 else 2
    rng = np.random.default_rng(2026)
    tasks = []
    for arm, rel in ARMS.items():
        links = link_names(rel)
        for i in range(per_arm):
            tasks.append((arm, rel, links[int(rng.integers(len(links)))], 1000 + i))
    with ProcessPoolExecutor(workers) as pool:
        rows = list(pool.map(one, tasks))
    print(
        "| arm | hits | no clean hit | eq. (8) | location set ∋ true | location best fit"
        " | set ∩ ≥ eq. (8), most proximal | unique set: best fit |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for arm in [*ARMS, "all"]:
        sel = [r for r in rows if arm in ("all", r["arm"])]
        ok = [r for r in sel if "error" not in r and r["true_link"] and r["quasi_static_contact"]]
        n = len(ok)

        def frac(pred, ok=ok, n=n) -> str:
            hits = sum(pred(r) for r in ok)
            return f"{hits}/{n} ({100 * hits / max(n, 1):.0f} %)"

        print(
            f"| {arm} | {len(sel)} | {len(sel) - n} |"
            f" {frac(lambda r: r['isolated_link'] == r['true_link'])} |"
            f" {frac(lambda r: r['true_link'] in (r['isolation_location_set'] or []))} |"
            f" {frac(lambda r: r['isolated_link_location'] == r['true_link'])} |"
            f" {frac(lambda r: r['isolated_link_combined'] == r['true_link'])} |"
            f" {uniq(ok)} |"
        )
    wrong = [
        r
        for r in rows
        if "error" not in r and r.get("isolated_link_location") != r.get("true_link")
    ]
    for r in wrong:
        print("  location wrong:", r)
    for r in rows:
        if "error" in r:
            print("  no clean hit:", r["arm"], r["link"], r["seed"], r["error"])
    delays = [r["detection_delay_s"] for r in rows if r.get("detection_delay_s") is not None]
    print(f"detection delay: max {max(delays) * 1000:.0f} ms over {len(delays)} detections;"
          f" false alarms: {sum(r.get('false_alarms') or 0 for r in rows)}")  # fmt: skip


if __name__ == "__main__":
    main()
