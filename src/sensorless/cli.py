"""Command line: ``sensorless run SCENARIO.toml --out DIR``. Parses, loads, calls the library."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from sensorless.config import ConfigError, read_toml
from sensorless.report.arm_figures import write_arm_figures
from sensorless.report.arm_summary import summarize_arm
from sensorless.report.figures import write_figures
from sensorless.report.files import write_log_csv, write_summary
from sensorless.report.summary import summarize
from sensorless.sim.arm_runner import build_model, run_arm
from sensorless.sim.arm_scenario import is_arm_scenario, load_arm_scenario
from sensorless.sim.plant import SimulationDiverged
from sensorless.sim.runner import run
from sensorless.sim.scenario import load_scenario


def _prepare_out(path: str) -> Path:
    """Create the output folder; drop an old ``summary.json``, which marks a complete one."""
    out = Path(path)
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").unlink(missing_ok=True)
    return out


def _run(args: argparse.Namespace) -> int:
    path = Path(args.scenario)
    if is_arm_scenario(read_toml(path)):
        return _run_arm(args)
    scenario = load_scenario(path)
    out = _prepare_out(args.out)
    result = run(scenario, seed=args.seed)
    write_log_csv(result.log, out / "log.csv")
    write_figures(scenario, result, out)
    summary = summarize(scenario, result)
    write_summary(summary, out / "summary.json")  # last: its presence means complete
    print(f"wrote {out}/summary.json, log.csv and 8 figures")
    for key in ("detection_s", "isolated_link", "switch_s", "f_mean", "s_rms_error"):
        print(f"  {key} = {summary[key]}")
    return 0


def _run_arm(args: argparse.Namespace) -> int:
    scenario = load_arm_scenario(args.scenario)
    out = _prepare_out(args.out)
    result = run_arm(scenario, seed=args.seed)
    write_log_csv(result.log, out / "log.csv")
    write_arm_figures(scenario, result, out)
    summary = summarize_arm(scenario, result, build_model(scenario))
    write_summary(summary, out / "summary.json")
    duration = float(result.log.t[-1])
    print(f"wrote {out}/summary.json, log.csv and figures")
    print(f"  closed loop with MuJoCo: {duration / result.wall_time:.1f}x real time")
    for key in ("contact_onset_s", "detection_s", "true_link", "isolated_link", "f_mean"):
        print(f"  {key} = {summary[key]}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``sensorless`` console script."""
    parser = argparse.ArgumentParser(prog="sensorless", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p_run = sub.add_parser("run", help="simulate a scenario file, write log, figures, summary")
    p_run.add_argument("scenario", help="scenario TOML file (see scenarios/)")
    p_run.add_argument("--out", required=True, help="output folder")
    p_run.add_argument("--seed", type=int, default=None, help="override sensors.seed")
    p_run.set_defaults(func=_run)
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except (ConfigError, SimulationDiverged) as exc:
        print(f"sensorless: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
