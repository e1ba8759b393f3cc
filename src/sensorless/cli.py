"""Command line: ``sensorless run SCENARIO.toml --out DIR``, ``sensorless calibrate --robot
ROBOT.toml LOG... --out THRESHOLDS.toml``, ``sensorless analyze --robot ROBOT.toml
--thresholds THRESHOLDS.toml LOG --out DIR``. Parses, loads, calls the library."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from sensorless.config import ConfigError, read_toml
from sensorless.offline.analysis import (
    CalibrationSettings,
    calibrate,
    find_events,
    load_thresholds,
    roc,
    signals,
    summarize_log,
    write_thresholds,
)
from sensorless.offline.figures import analysis_figures, roc_figure
from sensorless.offline.logfile import LogError
from sensorless.offline.robot import load_robot
from sensorless.report.arm_figures import write_arm_figures
from sensorless.report.arm_summary import summarize_arm
from sensorless.report.figures import write_figures
from sensorless.report.files import write_columns_csv, write_log_csv, write_summary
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


def _calibrate(args: argparse.Namespace) -> int:
    cfg = load_robot(args.robot)
    model = cfg.build_model()
    runs = [signals(cfg, model, p) for p in args.logs]
    settings = CalibrationSettings(margin=args.margin, collision_factor=args.collision_factor)
    th = calibrate(cfg, model, runs, settings)
    out = Path(args.out)
    names = ", ".join(Path(p).name for p in args.logs)
    write_thresholds(th, cfg, out, f"calibrated on {names}")
    print(f"wrote {out}")
    if args.report:
        report = _prepare_out(args.report)
        holdout = [signals(cfg, model, p) for p in args.holdout]
        contact = [signals(cfg, model, p) for p in args.contact]
        rows = roc(th, runs, holdout, contact)
        roc_figure(rows, report)
        summary = {
            "calibration_logs": [Path(p).name for p in args.logs],
            "holdout_logs": [Path(p).name for p in args.holdout],
            "contact_logs": [Path(p).name for p in args.contact],
            "thresholds": {k: getattr(th, k) for k in ("a", "b", "c", "coulomb", "beta")},
            "roc": rows,
        }
        write_summary(summary, report / "summary.json")
        print(f"wrote {report}/summary.json and roc.png")
        for row in rows:
            print("  " + ", ".join(f"{k} = {v:g}" for k, v in row.items()))
    return 0


def _analyze(args: argparse.Namespace) -> int:
    cfg = load_robot(args.robot)
    th = load_thresholds(args.thresholds, cfg)
    model = cfg.build_model()
    out = _prepare_out(args.out)
    run = signals(cfg, model, args.log)
    level = th.levels(run.qd, run.qdd)
    events = find_events(run, level, th.collision_factor)
    cols = {"t": run.t}
    for name, arr in (("r", run.r), ("level", level), ("tau", run.tau), ("qd", run.qd)):
        cols.update({f"{name}_{j + 1}": arr[:, j] for j in range(arr.shape[1])})
    write_columns_csv(cols, out / "residuals.csv")
    analysis_figures(
        run.t, run.r, level, th.collision_factor, run.tau, events, run.log.path.name, out
    )
    summary = summarize_log(run, th, events)
    write_summary(summary, out / "summary.json")
    print(f"wrote {out}/summary.json, residuals.csv, residuals.png, torques.png")
    for e in events:
        span = f"{e['start_s']:.3f}–{e['end_s']:.3f} s"
        print(f"  event {span}, link {e['link']}, collision {e['collision']}")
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
    p_cal = sub.add_parser("calibrate", help="per-joint thresholds from contact-free logs")
    p_cal.add_argument("--robot", required=True, help="robot TOML (e.g. examples/ur10e/robot.toml)")
    p_cal.add_argument("logs", nargs="+", help="contact-free CSV logs to calibrate on")
    p_cal.add_argument("--out", required=True, help="thresholds TOML to write")
    p_cal.add_argument("--margin", type=float, default=2.0, help="margin m (default 2.0)")
    p_cal.add_argument("--collision-factor", type=float, default=2.0, help="upper/lower level")
    p_cal.add_argument("--report", help="folder for the ROC (roc.png, summary.json)")
    p_cal.add_argument("--holdout", nargs="*", default=[], help="held-out contact-free logs")
    p_cal.add_argument("--contact", nargs="*", default=[], help="logs with contacts (ROC)")
    p_cal.set_defaults(func=_calibrate)
    p_an = sub.add_parser("analyze", help="collision events in a log")
    p_an.add_argument("--robot", required=True, help="robot TOML")
    p_an.add_argument("--thresholds", required=True, help="thresholds TOML from calibrate")
    p_an.add_argument("log", help="CSV log")
    p_an.add_argument("--out", required=True, help="output folder")
    p_an.set_defaults(func=_analyze)
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except (ConfigError, SimulationDiverged, LogError) as exc:
        print(f"sensorless: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
