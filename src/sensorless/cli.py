"""Command line, one thin function per command (parse, load, call the library, write):

* ``sensorless run SCENARIO.toml --out DIR`` — simulate any scenario;
* ``sensorless calibrate --robot ROBOT.toml LOG... --out THRESHOLDS.toml`` — thresholds;
* ``sensorless analyze --robot ROBOT.toml --thresholds THRESHOLDS.toml LOG --out DIR``;
* ``sensorless monitor --robot ROBOT.toml --thresholds THRESHOLDS.toml LOG`` — replay a log
  sample by sample through the live-robot monitor, one JSON line per event;
* ``sensorless scenario new --urdf URDF --out FILE.toml`` — a collision scenario for any arm.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import traceback
from collections.abc import Callable
from pathlib import Path

from sensorless import __version__
from sensorless.config import ConfigError, InputError

RUN_OUTPUTS = (
    "summary.json", "log.csv", "residuals.png", "joint_velocities.png", "torques.png",
    "contact_force.png", "force_norm.png", "s.png", "stroboscopic.png", "contact_angle.png",
    "stroboscopic_3d.png",
)  # fmt: skip
ANALYZE_OUTPUTS = ("summary.json", "residuals.csv", "residuals.png", "torques.png")
REPORT_OUTPUTS = ("summary.json", "roc.png")


def _output_file(path: str, inputs: tuple[str, ...], flag: str = "--out") -> Path:
    """A file to write (its folder is created); never a folder, never one of the inputs."""
    out = Path(path)
    if out.is_dir():
        raise ConfigError(f"{flag} {out}: is a folder, expected a file name")
    if out.resolve() in {Path(p).resolve() for p in inputs}:
        raise ConfigError(f"{flag} {out}: would overwrite an input file; name a new file")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{flag} {out}: cannot create its folder: {exc.strerror}") from exc
    if out.exists() and not os.access(out, os.W_OK):
        raise ConfigError(f"{flag} {out}: is not writable")
    return out


def _run(args: argparse.Namespace) -> int:
    from sensorless.report.figures import write_figures
    from sensorless.report.files import staged_folder, write_log_csv, write_summary
    from sensorless.report.summary import summarize
    from sensorless.sim.runner import build_model, run
    from sensorless.sim.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    out = Path(args.out)
    with staged_folder(out, RUN_OUTPUTS, (args.scenario,)) as stage:
        result = run(scenario, seed=args.seed)
        write_log_csv(result.log, stage / "log.csv")
        figs = write_figures(scenario, result, stage)
        summary = summarize(scenario, result, build_model(scenario))
        write_summary(summary, stage / "summary.json")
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
    _print_warnings(summary)
    return 0


def _print_warnings(summary: dict) -> None:
    """Each of the summary's ``warnings`` on its own line (stderr: they need attention)."""
    for w in summary.get("warnings", []):
        print(f"sensorless: warning: {w['code']}: {w['message']}", file=sys.stderr)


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
    from sensorless.report.files import check_output_folder, staged_folder, write_summary

    inputs = (args.robot, *args.logs, *args.holdout, *args.contact)
    out = _output_file(args.out, inputs)
    if args.report:
        check_output_folder(args.report, REPORT_OUTPUTS, (*inputs, out), "--report")
    cfg = load_robot(args.robot)
    model = cfg.build_model()
    runs = [signals(cfg, model, p) for p in args.logs]
    holdout = [signals(cfg, model, p) for p in args.holdout]  # read every input first
    contact = [signals(cfg, model, p) for p in args.contact]
    settings = CalibrationSettings(margin=args.margin, collision_factor=args.collision_factor)
    th = calibrate(cfg, model, runs, settings)
    rows = roc(th, runs, holdout, contact) if args.report else []
    names = ", ".join(Path(p).name for p in args.logs)
    if args.report:  # every result is computed: now write, the report first
        with staged_folder(args.report, REPORT_OUTPUTS, (*inputs, out), "--report") as stage:
            roc_figure(rows, stage)
            summary = {
                "calibration_logs": [Path(p).name for p in args.logs],
                "holdout_logs": [Path(p).name for p in args.holdout],
                "contact_logs": [Path(p).name for p in args.contact],
                "thresholds": {k: getattr(th, k) for k in ("a", "b", "c", "coulomb", "beta")},
                "roc": rows,
            }
            write_summary(summary, stage / "summary.json")
    write_thresholds(th, cfg, out, f"calibrated on {names}")
    print(f"wrote {out}")
    if args.report:
        print(f"wrote {args.report}/summary.json and roc.png")
        for row in rows:
            print("  " + ", ".join(f"{k} = {v:g}" for k, v in row.items()))
    return 0


def _analyze(args: argparse.Namespace) -> int:
    from sensorless.offline.analysis import find_events, load_thresholds, signals, summarize_log
    from sensorless.offline.figures import analysis_figures
    from sensorless.offline.robot import load_robot
    from sensorless.report.files import staged_folder, write_columns_csv, write_summary

    cfg = load_robot(args.robot)
    th = load_thresholds(args.thresholds, cfg)
    model = cfg.build_model()
    out = Path(args.out)
    with staged_folder(out, ANALYZE_OUTPUTS, (args.robot, args.thresholds, args.log)) as stage:
        sig = signals(cfg, model, args.log)
        level = th.levels(sig.qd, sig.qdd)
        events = find_events(sig, level, th.collision_factor)
        cols = {"t": sig.t}
        for name, arr in (("r", sig.r), ("level", level), ("tau", sig.tau), ("qd", sig.qd)):
            cols.update({f"{name}_{j + 1}": arr[:, j] for j in range(arr.shape[1])})
        write_columns_csv(cols, stage / "residuals.csv")
        analysis_figures(
            sig.t, sig.r, level, th.collision_factor, sig.tau, events, sig.log.path.name, stage
        )
        summary = summarize_log(sig, th, events)
        write_summary(summary, stage / "summary.json")
    print(f"wrote {out}/summary.json, residuals.csv, residuals.png, torques.png")
    for e in events:
        span = f"{e['start_s']:.3f}–{e['end_s']:.3f} s"
        print(f"  event {span}, link {e['link']}, collision {e['collision']}")
    _print_warnings(summary)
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


def _count(text: str) -> int:
    """argparse type: an integer >= 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {value}")
    return value


def _above(bound: float) -> Callable[[str], float]:
    """argparse type: a finite number > ``bound``."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected a number > {bound:g}, got {text!r}"
            ) from None
        if not (math.isfinite(value) and value > bound):
            raise argparse.ArgumentTypeError(f"expected a number > {bound:g}, got {value}")
        return value

    return parse


def _scenario_new(args: argparse.Namespace) -> int:
    from sensorless.report.files import write_file_atomic
    from sensorless.sim.generate import new_scenario

    out = _output_file(args.out, ())
    gen = new_scenario(args.urdf, Path.cwd(), args.link, args.speed, args.seed)
    write_file_atomic(out, gen.text)
    p = gen.placement
    print(
        f"wrote {out}: link {gen.link_name} (joint {p.link}) meets the obstacle at"
        f" {p.speed:.3f} m/s, contact at {p.onset:.3f} s"
        f" (motion {gen.attempts} drawn from seed {args.seed})"
    )
    return 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sensorless", description=__doc__)
    parser.add_argument("--version", action="version", version=f"sensorless {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    p_run = sub.add_parser("run", help="simulate a scenario file, write log, figures, summary")
    p_run.add_argument("scenario", help="scenario TOML file (see scenarios/)")
    p_run.add_argument("--out", required=True, help="output folder")
    p_run.add_argument("--seed", type=_count, default=None, help="override sensors.seed")
    p_run.set_defaults(func=_run)
    p_cal = sub.add_parser("calibrate", help="per-joint thresholds from contact-free logs")
    p_cal.add_argument("--robot", required=True, help="robot TOML (e.g. examples/ur10e/robot.toml)")
    p_cal.add_argument("logs", nargs="+", help="contact-free CSV logs to calibrate on")
    p_cal.add_argument("--out", required=True, help="thresholds TOML to write")
    p_cal.add_argument("--margin", type=_above(0.0), default=2.0, help="margin m (default 2.0)")
    p_cal.add_argument(
        "--collision-factor", type=_above(1.0), default=2.0, help="upper/lower level, > 1"
    )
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
    p_sc = sub.add_parser("scenario", help="make scenario files")
    sc_sub = p_sc.add_subparsers(dest="scenario_command", required=True)
    p_new = sc_sub.add_parser("new", help="a collision scenario for any serial arm from its URDF")
    p_new.add_argument("--urdf", required=True, help="URDF path, or example-robot-data:<path>")
    p_new.add_argument("--out", required=True, help="scenario TOML to write")
    p_new.add_argument("--link", default=None, help="URDF link to hit (default: the last one)")
    p_new.add_argument(
        "--speed", type=_above(0.0), default=0.5, help="normal speed of the hit [m/s] (0.5)"
    )
    p_new.add_argument("--seed", type=_count, default=0, help="seed of the drawn motion (0)")
    p_new.set_defaults(func=_scenario_new)
    p_mon = sub.add_parser("monitor", help="replay a log through the live monitor (JSON lines)")
    p_mon.add_argument("--robot", required=True, help="robot TOML")
    p_mon.add_argument("--thresholds", required=True, help="thresholds TOML from calibrate")
    p_mon.add_argument("log", help="CSV log")
    p_mon.set_defaults(func=_monitor)
    return parser


EXTRAS = {"matplotlib": "plot", "mujoco": "sim"}  # optional module → the extra that installs it


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``sensorless`` console script and of ``python -m sensorless``.

    Exit codes: 0 done; 2 a bad input or argument (one line on stderr naming the file, key,
    row or column, and what to do); 3 an internal error — a bug, reported as one, with the
    traceback saved to a file."""
    from sensorless.sim.plant import SimulationDiverged

    args = _parser().parse_args(argv)
    try:
        return int(args.func(args))
    except (InputError, SimulationDiverged) as exc:
        print(f"sensorless: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a file or folder the user named: unreadable, unwritable, full disk
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"sensorless: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except ModuleNotFoundError as exc:
        extra = EXTRAS.get((exc.name or "").split(".")[0])
        if extra is None:
            return _internal_error(args)
        print(
            f"sensorless: error: {args.command} needs {exc.name}, an optional dependency:"
            f" pip install 'sensorless[{extra}]'",
            file=sys.stderr,
        )
        return 2
    except KeyboardInterrupt:
        print("sensorless: interrupted; no output was completed", file=sys.stderr)
        return 130
    except Exception:
        return _internal_error(args)


def _internal_error(args: argparse.Namespace) -> int:
    """An exception no input explains: a bug. Say so, keep the traceback, exit 3."""
    kind, exc, _ = sys.exc_info()
    fd, name = tempfile.mkstemp(prefix="sensorless-traceback-", suffix=".txt")
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(f"sensorless {__version__}, command: {sys.argv!r}\n\n")
        f.write(traceback.format_exc())
    kind_name = kind.__name__ if kind else "error"
    print(
        f"sensorless: internal error (a bug in sensorless {__version__}, not in your input):"
        f" {kind_name}: {exc}. The traceback is in {name}; please report it to the"
        f" sensorless maintainers with the command you ran ({args.command}) and that file.",
        file=sys.stderr,
    )
    return 3


if __name__ == "__main__":
    raise SystemExit(main())
