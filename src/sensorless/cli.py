"""Command line, one thin function per command (parse, load, call the library, write):

* ``sensorless run SCENARIO.toml --out DIR`` — simulate any scenario;
* ``sensorless calibrate --robot ROBOT.toml LOG... --out THRESHOLDS.toml`` — thresholds;
* ``sensorless analyze --robot ROBOT.toml --thresholds THRESHOLDS.toml LOG --out DIR``;
* ``sensorless monitor --robot ROBOT.toml --thresholds THRESHOLDS.toml LOG`` — replay a log
  sample by sample through the live-robot monitor, one JSON line per event.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from sensorless import __version__
from sensorless.config import ConfigError


def _prepare_out(path: str) -> Path:
    """Create the output folder; drop an old ``summary.json``, which marks a complete one."""
    out = Path(path)
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").unlink(missing_ok=True)
    return out


def _run(args: argparse.Namespace) -> int:
    from sensorless.report.figures import write_figures
    from sensorless.report.files import write_log_csv, write_summary
    from sensorless.report.summary import summarize
    from sensorless.sim.runner import build_model, run
    from sensorless.sim.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    out = _prepare_out(args.out)
    result = run(scenario, seed=args.seed)
    write_log_csv(result.log, out / "log.csv")
    figs = write_figures(scenario, result, out)
    summary = summarize(scenario, result, build_model(scenario))
    write_summary(summary, out / "summary.json")  # last: its presence means complete
    duration = float(result.log.t[-1])
    print(f"wrote {out}/summary.json, log.csv and {len(figs)} figures")
    print(f"  closed loop: {duration / result.wall_time:.1f}x real time")
    for key in (
        "contact_onset_s",
        "detection_s",
        "true_link",
        "isolated_link",
        "switch_s",
        "f_mean",
    ):
        print(f"  {key} = {summary[key]}")
    return 0


def _calibrate(args: argparse.Namespace) -> int:
    from sensorless.offline.analysis import (
        CalibrationSettings,
        calibrate,
        roc,
        signals,
        write_thresholds,
    )
    from sensorless.offline.figures import roc_figure
    from sensorless.offline.robot import load_robot
    from sensorless.report.files import write_summary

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
    from sensorless.offline.analysis import find_events, load_thresholds, signals, summarize_log
    from sensorless.offline.figures import analysis_figures
    from sensorless.offline.robot import load_robot
    from sensorless.report.files import write_columns_csv, write_summary

    cfg = load_robot(args.robot)
    th = load_thresholds(args.thresholds, cfg)
    model = cfg.build_model()
    out = _prepare_out(args.out)
    sig = signals(cfg, model, args.log)
    level = th.levels(sig.qd, sig.qdd)
    events = find_events(sig, level, th.collision_factor)
    cols = {"t": sig.t}
    for name, arr in (("r", sig.r), ("level", level), ("tau", sig.tau), ("qd", sig.qd)):
        cols.update({f"{name}_{j + 1}": arr[:, j] for j in range(arr.shape[1])})
    write_columns_csv(cols, out / "residuals.csv")
    analysis_figures(
        sig.t, sig.r, level, th.collision_factor, sig.tau, events, sig.log.path.name, out
    )
    summary = summarize_log(sig, th, events)
    write_summary(summary, out / "summary.json")
    print(f"wrote {out}/summary.json, residuals.csv, residuals.png, torques.png")
    for e in events:
        span = f"{e['start_s']:.3f}–{e['end_s']:.3f} s"
        print(f"  event {span}, link {e['link']}, collision {e['collision']}")
    return 0


def _monitor(args: argparse.Namespace) -> int:
    from sensorless.offline.analysis import load_thresholds
    from sensorless.offline.replay import cost_of, replay
    from sensorless.offline.robot import load_robot

    cfg = load_robot(args.robot)
    th = load_thresholds(args.thresholds, cfg)
    costs: list[float] = []
    for line in replay(cfg, th, args.log, costs):
        print(json.dumps(line, ensure_ascii=False), flush=True)
    c = cost_of(costs)
    print(
        json.dumps(
            {
                "type": "cost",
                "samples": c.samples,
                "median_us": round(c.median_us, 2),
                "p99_us": round(c.p99_us, 2),
                "max_us": round(c.max_us, 2),
            }
        )
    )
    return 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sensorless", description=__doc__)
    parser.add_argument("--version", action="version", version=f"sensorless {__version__}")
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
    p_mon = sub.add_parser("monitor", help="replay a log through the live monitor (JSON lines)")
    p_mon.add_argument("--robot", required=True, help="robot TOML")
    p_mon.add_argument("--thresholds", required=True, help="thresholds TOML from calibrate")
    p_mon.add_argument("log", help="CSV log")
    p_mon.set_defaults(func=_monitor)
    return parser


EXTRAS = {"matplotlib": "plot", "mujoco": "sim"}  # optional module → the extra that installs it


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``sensorless`` console script and of ``python -m sensorless``."""
    from sensorless.offline.logfile import LogError
    from sensorless.sim.plant import SimulationDiverged

    args = _parser().parse_args(argv)
    try:
        return int(args.func(args))
    except (ConfigError, SimulationDiverged, LogError) as exc:
        print(f"sensorless: error: {exc}", file=sys.stderr)
        return 2
    except ModuleNotFoundError as exc:
        extra = EXTRAS.get((exc.name or "").split(".")[0])
        if extra is None:
            raise
        print(
            f"sensorless: error: {args.command} needs {exc.name}, an optional dependency:"
            f" pip install 'sensorless[{extra}]'",
            file=sys.stderr,
        )
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
