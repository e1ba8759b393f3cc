"""A catalogue of bad inputs, each with the message it must get.

Every case runs the command line in-process (``sensorless.cli.main``) on files built from
the repository's own examples with one thing wrong. Each must end with exit code 2 and one
line on stderr that matches the case's expected message (it names the file, key, row or
column and the rule), no traceback, no input file changed and no output written. The
``WARN`` cases are inputs that are not errors but must not pass silently: exit 0 and the
named warning or sensor-fault report.
"""

from __future__ import annotations

import gzip
import json
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from sensorless import cli

ROOT = Path(__file__).resolve().parents[1]
EX = ROOT / "examples" / "ur10e"
DATA = EX / "data"
PAPER = ROOT / "scenarios" / "paper_2r.toml"
PANDA = ROOT / "scenarios" / "panda" / "panda_link7.toml"

ROBOT_TEXT = (
    (EX / "robot.toml")
    .read_text()
    .replace('urdf = "data/ur10e.urdf"', f'urdf = "{(DATA / "ur10e.urdf").as_posix()}"')
)
STATIC = "\n".join((DATA / "static_pose_p1.csv").read_text().splitlines()[:300]) + "\n"
PUSH = (DATA / "collision_push_pose_1.csv").read_text()
MOVING = "\n".join((DATA / "moving_20_02_05-20sec_12harm.csv").read_text().splitlines()[:800])
SHORT_PAPER = PAPER.read_text().replace("duration = 20.0", "duration = 0.2")
SHORT_PANDA = PANDA.read_text().replace("duration = 3.0", "duration = 0.02")


@dataclass(frozen=True)
class Case:
    """One bad input: ``files`` to write (name → text or bytes), the command line (``{tmp}``
    is the case's folder), the message expected on stderr (a regex) and the exit code."""

    id: str
    files: dict[str, str | bytes]
    argv: tuple[str, ...]
    expect: str
    code: int = 2
    outputs: tuple[str, ...] = ("out",)  # must not exist afterwards (for code 2)
    setup: Callable[[Path], None] | None = field(default=None, compare=False)


def _sub(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


# ----------------------------------------------------------------------------- scenarios
def scenario(
    id: str, old: str, new: str, expect: str, base: str = SHORT_PAPER, code: int = 2
) -> Case:
    text = _sub(base, old, new) if old else base + new
    argv = ("run", "{tmp}/s.toml", "--out", "{tmp}/out")
    return Case(id, {"s.toml": text}, argv, expect, code, () if code == 0 else ("out",))


SCENARIO_CASES = [
    scenario("unknown key", "seed = 0", "seed = 0\nsed = 1", r"unknown key sensors\.sed"),
    scenario("unknown table", "", "\n[foo]\na = 1\n", r"unknown (key|table).*foo"),
    scenario("missing table", "[observer]\nK = [50.0, 50.0]", "", r"missing.*observer"),
    scenario("K negative", "K = [50.0, 50.0]", "K = [-50.0, 50.0]", r"observer\.K.*> 0"),
    scenario("K zero", "K = [50.0, 50.0]", "K = [0.0, 50.0]", r"observer\.K.*> 0"),
    scenario("K short", "K = [50.0, 50.0]", "K = [50.0]", r"observer\.K.*2"),
    scenario("K string", "K = [50.0, 50.0]", 'K = "fifty"', r"observer\.K must be an array"),
    scenario("K nan", "K = [50.0, 50.0]", "K = [nan, 50.0]", r"observer\.K\[0\] must be finite"),
    scenario("K inf", "K = [50.0, 50.0]", "K = [inf, 50.0]", r"observer\.K\[0\] must be finite"),
    scenario(
        "K over 2 / T_s",
        "K = [50.0, 50.0]",
        "K = [1e9, 50.0]",
        r"observer\.K = \[1000000000\.0, 50\.0\] 1/s: K·T_s must be <= 2 at simulation\.contr",
    ),
    scenario(
        "starts inside the obstacle",
        "center = [0.4, 0.0]",
        "center = [0.0, -0.4]",
        r"started_in_contact: the arm is in contact within the first sample",
        code=0,
    ),
    scenario("duration negative", "duration = 0.2", "duration = -1.0", r"simulation\.duration"),
    scenario("duration zero", "duration = 0.2", "duration = 0.0", r"simulation\.duration"),
    scenario(
        "duration below a period", "duration = 0.2", "duration = 0.0004", r"simulation\.duration"
    ),
    scenario("period zero", "control_period = 0.001", "control_period = 0.0", r"control_period"),
    scenario(
        "plant step above period",
        "step = 0.0005",
        "step = 0.002",
        r"control_period \(0\.001\) must be a whole number of plant\.step \(0\.002\)",
    ),
    scenario("plant step negative", "step = 0.0005", "step = -0.001", r"plant\.step"),
    scenario("plant kind", 'kind = "rk4"', 'kind = "bullet"', r"plant\.kind"),
    scenario("model unknown", 'model = "planar2r"', 'model = "planar3r"', r"robot\.model"),
    scenario("q0 short", "q0 = [0.0, 0.0]", "q0 = [0.0]", r"simulation\.q0.*2"),
    scenario("q0 text", "q0 = [0.0, 0.0]", 'q0 = ["a", 0.0]', r"simulation\.q0\[0\] must be a num"),
    scenario("q_goal long", "q_goal = [1.5707963267948966, 0.0]", "q_goal = [1, 0, 0]", r"q_goal"),
    scenario("thresholds zero", "thresholds = [0.02, 0.02]", "thresholds = [0.0, 0.02]", r"thres"),
    scenario(
        "thresholds negative", "thresholds = [0.02, 0.02]", "thresholds = [-1, 0.02]", r"thres"
    ),
    scenario("arming negative", "arming_delay = 0.15", "arming_delay = -0.1", r"arming_delay"),
    scenario("Kp negative", "Kp = [8.5193, 36.0]", "Kp = [-8.5193, 36.0]", r"free_motion\.Kp"),
    scenario("Kd short", "Kd = [5.8376, 4.2]", "Kd = [5.8376]", r"free_motion\.Kd"),
    scenario("on_collision", 'on_collision = "none"', 'on_collision = "panic"', r"on_collision"),
    scenario("velocity kind", 'velocity = "differentiated"', 'velocity = "guess"', r"velocity"),
    scenario(
        "velocity filter negative", "velocity_filter = 0.02", "velocity_filter = -0.02", r"filter"
    ),
    scenario("counts zero", "counts_per_turn = [8192, 4096]", "counts_per_turn = [0, 4096]", "cou"),
    scenario("seed negative", "seed = 0", "seed = -1", r"sensors\.seed"),
    scenario("seed float", "seed = 0", "seed = 0.5", r"sensors\.seed must be an integer"),
    scenario("v_thres zero", "v_thres = 0.015", "v_thres = 0.0", r"supervisor\.v_thres"),
    scenario("dwell negative", "dwell = 0.175", "dwell = -0.1", r"supervisor\.dwell"),
    scenario("supervisor test", 'test = "displacement"', 'test = "vibes"', r"supervisor\.test"),
    scenario("f_d negative", "f_d = 0.1", "f_d = -0.1", r"hybrid\.f_d"),
    scenario("K_Pf negative", "K_Pf = 0.01", "K_Pf = -0.01", r"hybrid\.K_Pf"),
    scenario("s_component", "s_frequency = 0.1", "s_frequency = 0.1\ns_component = 3", r"s_comp"),
    scenario("s_clock", 's_clock = "run"', 's_clock = "wall"', r"hybrid\.s_clock.*'run', 'switch'"),
    scenario("obstacle type", 'type = "circle"', 'type = "cloud"', r"obstacles\[0\]\.type"),
    scenario("radius negative", "radius = 0.2", "radius = -0.2", r"radius"),
    scenario("radius zero", "radius = 0.2", "radius = 0.0", r"radius"),
    scenario("stiffness negative", "stiffness = 50.0", "stiffness = -50.0", r"stiffness"),
    scenario("stiffness nan", "stiffness = 50.0", "stiffness = nan", r"stiffness.*finite"),
    scenario("damping negative", "damping = 0.0", "damping = -1.0", r"damping"),
    scenario("center short", "center = [0.4, 0.0]", "center = [0.4]", r"center"),
    scenario("key in the wrong table", "", "\nobstacles = 3\n", r"unknown key report\.obstacles"),
    scenario("planar param negative", "m1 = 0.193", "m1 = -0.193", r"planar2r\.m1|m1"),
    scenario("toml syntax", "seed = 0", "seed = = 0", r"s\.toml is not valid TOML"),
    scenario("duplicate key", "seed = 0", "seed = 0\nseed = 1", r"not valid TOML"),
    scenario("report negative", "settle_after_switch = 6.0", "settle_after_switch = -1", r"settle"),
    scenario(
        "residual filter negative",
        "K = [50.0, 50.0]",
        "K = [50.0, 50.0]\nresidual_filter = -0.1",
        r"residual_filter",
    ),
    scenario(
        "urdf with planar2r parameters",
        'model = "planar2r"',
        'urdf = "nowhere.urdf"',
        r"\[robot\.planar2r\] is for robot\.model = 'planar2r', not a URDF",
    ),
    scenario(
        "urdf missing",
        'model = "planar2r"',
        'urdf = "nowhere.urdf"',
        r"robot\.urdf: no file .*nowhere\.urdf",
        re.sub(r"\[robot\.planar2r\][^\[]*", "", SHORT_PAPER),
    ),
    scenario(
        "panda locked joint misspelled",
        "panda_finger_joint1 =",
        "panda_fnger_joint1 =",
        r"panda_fnger_joint1",
        SHORT_PANDA,
    ),
    scenario(
        "panda plant payload on no link",
        "[detection]",
        '[plant.payload]\nlink = "nope"\nmass = 1.0\ncom = [0.0, 0.0, 0.1]\n[detection]',
        r"plant\.payload\.link: 'nope' is not a link of panda_collision\.urdf \(",
        SHORT_PANDA,
    ),
    scenario(
        "panda payload inertia no body",
        "[detection]",
        '[plant.payload]\nlink = "panda_link7"\nmass = 1.0\ncom = [0.0, 0.0, 0.1]\n'
        "inertia = [1.0, 0.0, 0.0, 1.0, 0.0, 3.0]\n[detection]",
        r"plant\.payload\.inertia: .*triangle",
        SHORT_PANDA,
    ),
    scenario(
        "panda friction lengths differ",
        "[detection]",
        "[plant.friction]\nviscous = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1]\n"
        "coulomb = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]\n[detection]",
        r"plant\.friction\.coulomb has 7 entries and plant\.friction\.viscous 6",
        SHORT_PANDA,
    ),
    # not errors, but never silent: exit 0 and the named warning
    scenario(
        "WARN panda obstacle overlapping at t = 0",
        "center = [0.191598, 0.456286, 0.658027]",
        "center = [0.0, 0.0, 0.45]",
        r"warning: started_in_contact: the arm is in contact within the first sample",
        SHORT_PANDA,
        code=0,
    ),
    scenario(
        "WARN 2R obstacle too stiff for the plant step",
        "stiffness = 50.0",
        "stiffness = 1e6",
        r"warning: plant_step_too_coarse: obstacles\[0\]: stiffness 1e\+06 N/m.*set plant\.step"
        r" <= 2\.1e-05 s",
        code=0,
    ),
    scenario(
        "WARN 2R arm starts inside the obstacle",
        "center = [0.4, 0.0]",
        "center = [0.15, -0.4]",
        r"warning: started_in_contact",
        code=0,
    ),
    scenario(
        "2R gains that diverge",
        "Kp = [8.5193, 36.0]",
        "Kp = [1e12, 1e12]",
        r"(plant state not finite by t|the sensors read a fault).* look at the gains"
        r" \(free_motion\.Kp",
        SHORT_PAPER.replace("duration = 0.2", "duration = 0.5"),
    ),
    scenario(
        "WARN panda obstacle fixed in the world (stiffness = inf)",
        "stiffness = 1000.0",
        "stiffness = inf",
        r"warning: never_touched",
        SHORT_PANDA,
        code=0,
    ),
    scenario(
        "WARN obstacle out of reach",
        "center = [0.4, 0.0]",
        "center = [3.0, 0.0]",
        r"warning: never_touched: the arm never touched an obstacle",
        code=0,
    ),
    scenario(
        "panda locked finger beyond its limits",
        "panda_finger_joint1 = 0.0",
        "panda_finger_joint1 = 5.0",
        r"locked joint 'panda_finger_joint1' = 5\.0 is outside its URDF limits \[0, 0\.04\]",
        SHORT_PANDA,
    ),
    scenario(
        "panda q0 short",
        "q0 = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]",
        "q0 = [0.0]",
        r"simulation\.q0 must have 7 entries \(one per joint\), got 1",
        SHORT_PANDA,
    ),
    scenario(
        "panda effort limits not a bool",
        "[robot]",
        "[robot]\neffort_limits = [-1, 1, 1, 1, 1, 1, 1]",
        r"robot\.effort_limits must be true or false",
        SHORT_PANDA,
    ),
]


# -------------------------------------------------------------------------------- robots
def robot(id: str, old: str, new: str, expect: str) -> Case:
    text = _sub(ROBOT_TEXT, old, new) if old else ROBOT_TEXT + new
    return Case(
        id,
        {"r.toml": text, "log.csv": STATIC},
        ("calibrate", "--robot", "{tmp}/r.toml", "{tmp}/log.csv", "--out", "{tmp}/out"),
        expect,
    )


ROBOT_CASES = [
    robot("robot unknown key", 'name = "ur10e"', 'name = "ur10e"\ncolour = 1', r"unknown key"),
    robot("robot missing [log]", "[log]", "[logg]", r"unknown key logg|missing table \[log\]"),
    robot(
        "robot urdf missing",
        f'urdf = "{(DATA / "ur10e.urdf").as_posix()}"',
        'urdf = "/nowhere/x.urdf"',
        r"robot\.urdf: no file /nowhere/x\.urdf",
    ),
    robot(
        "gravity short",
        "gravity = [0.0, 0.0, -9.81]",
        "gravity = [0.0, -9.81]",
        r"robot\.gravity must have 3 entries, got 2",
    ),
    robot(
        "drive gains short",
        "drive_gains = [10.0, ",
        "drive_gains = [",
        r"robot\.drive_gains must have 6 entries",
    ),
    robot(
        "drive gains zero",
        "drive_gains = [10.0, ",
        "drive_gains = [0.0, ",
        r"drive_gains must be nonzero",
    ),
    robot(
        "armature negative",
        "armature = [0.0, ",
        "armature = [-1.0, ",
        r"robot.armature must be >= 0 kg·m², got \[-1.0",
    ),
    robot(
        "K length",
        "K = [10.0, 10.0, 10.0, 10.0, 10.0, 10.0]",
        "K = [10.0]",
        r"observer\.K must have 6 entries",
    ),
    robot("K zero", "K = [10.0, 10.0,", "K = [0.0, 10.0,", r"observer\.K must be > 0"),
    robot("K negative", "K = [10.0, 10.0,", "K = [-10.0, 10.0,", r"observer\.K must be > 0"),
    robot(
        "viscous short",
        "viscous = [21.2560035178975, ",
        "viscous = [",
        r"friction\.coulomb has 6 entries and friction\.viscous 5: one per joint in each",
    ),
    robot(
        "smooth velocity 0",
        "smooth_velocity = 0.01",
        "smooth_velocity = 0.0",
        r"friction\.smooth_velocity must be > 0",
    ),
    robot(
        "locked joint misspelled",
        "[robot]",
        "[robot]\nlocked_joints = { wrist_9_joint = 0.0 }",
        r"wrist_9_joint.*not in",
    ),
    robot(
        "link joint unknown",
        'joint = "wrist_3_joint"',
        'joint = "wrist_4_joint"',
        r"'wrist_4_joint' is not an unlocked joint",
    ),
    robot(
        "link joint twice",
        'joint = "wrist_3_joint"',
        'joint = "wrist_2_joint"',
        r"links\[5\]\.joint: 'wrist_2_joint' is given twice",
    ),
    robot("link mass zero", "0.222170406447329]", "0.0]", r"links\[5\]\.standard.*mass"),
    robot("link mass negative", "0.222170406447329]", "-0.2]", r"links\[5\]\.standard.*mass"),
    robot(
        "link inertia negative",
        "standard = [0.0283844456390803,",
        "standard = [-0.0283844456390803,",
        r"links\[5\]\.standard.*(negative principal moment|triangle)",
    ),
    robot(
        "link inertia triangle",
        "standard = [0.0283844456390803,",
        "standard = [0.9,",
        r"links\[5\]\.standard.*triangle inequality",
    ),
    robot(
        "link standard short",
        "standard = [0.0283844456390803, ",
        "standard = [",
        r"links\[5\]\.standard must have 10 entries",
    ),
    robot("log columns small", "columns = 31", "columns = 1", r"log\.columns must be >= 2, got 1"),
    robot(
        "log q outside",
        "q = [2, 3, 4, 5, 6, 7]",
        "q = [2, 3, 4, 5, 6, 70]",
        r"log\.q: column 70 is outside 1\.\.31",
    ),
    robot(
        "log q duplicated",
        "q = [2, 3, 4, 5, 6, 7]",
        "q = [2, 2, 4, 5, 6, 7]",
        r"log\.q: column 2 is also log\.q",
    ),
    robot(
        "log current = qd",
        "current = [14, 15, 16, 17, 18, 19]",
        "current = [8, 9, 10, 11, 12, 13]",
        r"log\.current: column 8 is also log\.qd",
    ),
    robot("log time = q", "time = 1", "time = 2", r"log\.q: column 2 is also log\.time"),
    robot(
        "log both current and torque",
        "current = [14",
        "torque = [20, 21, 22, 23, 24, 25]\ncurrent = [14",
        r"exactly one of current",
    ),
    robot("log q short", "q = [2, 3, 4, 5, 6, 7]", "q = [2, 3, 4, 5, 6]", r"log\.(qd|q)"),
    robot("log time unit", "time = 1", 'time = 1\ntime_unit = "min"', r"log\.time_unit"),
    robot("log angle unit", "time = 1", 'time = 1\nangle_unit = "grad"', r"log\.angle_unit"),
    robot("log delimiter", "time = 1", 'time = 1\ndelimiter = ",,"', r"log\.delimiter must be one"),
    robot("log header negative", "time = 1", "time = 1\nheader_rows = -1", r"log\.header_rows"),
    robot("robot toml syntax", "[observer]", "[observer", r"r\.toml is not valid TOML"),
    robot(
        "log format", "columns = 31", 'columns = 31\nformat = "hdf5"', r"log\.format must be one"
    ),
    robot(
        "bag with CSV keys",
        "columns = 31",
        'columns = 31\nformat = "rosbag"\ntopic = "/joint_states"\neffort = "current"',
        r"log\.columns is for CSV logs",
    ),
    robot("CSV with a topic", "columns = 31", 'columns = 31\ntopic = "/js"', r"log\.topic is for"),
    robot("links not array", "[[links]]", "[links]", r"r\.toml is not valid TOML"),
]


# ---------------------------------------------------------------------------------- logs
def log(id: str, text: str | bytes, expect: str, code: int = 2) -> Case:
    return Case(
        id,
        {"r.toml": ROBOT_TEXT, "log.csv": text},
        ("calibrate", "--robot", "{tmp}/r.toml", "{tmp}/log.csv", "--out", "{tmp}/out"),
        expect,
        code,
    )


def _rows() -> list[str]:
    return STATIC.splitlines()


def _edit(row: int, column: int, value: str) -> str:
    lines = _rows()
    cells = lines[row - 1].split(",")
    cells[column - 1] = value
    lines[row - 1] = ",".join(cells)
    return "\n".join(lines) + "\n"


LOG_CASES = [
    log("empty file", "", r"log\.csv: needs at least 2 rows, has 0"),
    log("one row", _rows()[0] + "\n", r"needs at least 2 rows, has 1"),
    log("blank lines only", "\n\n\n", r"needs at least 2 rows"),
    log("truncated last line", STATIC[:-40], r"log\.csv: row 300 has \d+ columns, expected 31"),
    log("extra column", _edit(10, 31, "0.0,1.0"), r"row 10 has 32 columns, expected 31"),
    log("missing column", _edit(10, 31, "").replace(",\n", "\n", 1), r"columns, expected 31"),
    log("text cell", _edit(20, 5, "abc"), r"row 20, column 5: 'abc' is not a number"),
    log("empty cell", _edit(20, 5, ""), r"row 20, column 5: '' is not a number"),
    log("nan cell", _edit(21, 3, "nan"), r"row 21, column 3 is nan \(not finite\)"),
    log("inf cell", _edit(22, 14, "inf"), r"row 22, column 14 is inf \(not finite\)"),
    log("duplicated time stamp", _edit(30, 1, _rows()[28].split(",")[0]), r"row 30, column 1"),
    log("time going back", _edit(30, 1, "0.0"), r"row 30, column 1: time .* does not increase"),
    log(
        "semicolons",
        STATIC.replace(",", ";"),
        r"row 1 has 1 columns, expected 31 \(it holds ';': is log\.delimiter = ';'\?\)",
    ),
    log("tabs", STATIC.replace(",", "\t"), r"row 1 has 1 columns, expected 31 \(it holds '\\t'"),
    log("decimal commas", STATIC.replace(".", ","), r"columns, expected 31"),
    log("header row", "t,q1,q2\n" + STATIC, r"row 1 has 3 columns"),
    log("non UTF-8", STATIC.encode() + b"\xff\xfe\n", r"log\.csv: is not UTF-8 text \(byte 0xff"),
    log("utf-16", STATIC.encode("utf-16"), r"is not UTF-8 text"),
    log("damaged gzip", gzip.compress(STATIC.encode())[:50], r"damaged gzip"),
    log(
        "1e6 A current glitch",
        _edit(150, 15, "1000000"),
        r"log\.csv: 1 sensor fault\(s\), row 150: tau\[2\] = \S+ N·m exceeds ±660",
    ),
    log(
        "1e300 sample",
        _edit(150, 16, "1e300"),
        r"row 150: tau\[3\] = 8\.4566e\+300 is beyond ±1e\+100",
    ),
    log("q in degrees", _edit(150, 3, "-111.5"), r"row 150: q\[2\] = -111\.5 rad is outside"),
    log("q_dot huge", _edit(150, 9, "50"), r"row 150: qd\[2\] = 50 rad/s exceeds ±4\.71"),
    log(
        "encoder glitch",
        _edit(150, 2, "1.5"),
        r"row 150: q\[1\] = 1\.5 rad jumps from .* an encoder glitch",
    ),
]
LOG_CASES += [
    log("underscore in a number", _edit(40, 6, "1_000"), r"row 40, column 6: '1_000' is not a"),
    log("full-width digit", _edit(41, 6, "\uff11"), r"row 41, column 6: '１' is not a number"),
    log("NUL byte", _edit(42, 6, "\x000.5"), r"row 42, column 6: '\\x000\.5' is not a number"),
    log(
        "every q in degrees",
        "\n".join(
            ",".join(
                f"{float(c) * 57.29578:.4f}" if 2 <= k <= 7 else c
                for k, c in enumerate(ln.split(","), start=1)
            )
            for ln in _rows()
        ),
        r"rather a wrong unit or column in \[log\]|a unit or a column is wrong",
    ),
    log(
        "time in ms read as s",
        "\n".join(
            ",".join([f"{float(ln.split(',')[0]) * 1000:.1f}", *ln.split(",")[1:]])
            for ln in MOVING.splitlines()
        ),
        r"the measured velocity \(log\.qd\) is 1e\+03 times the derivative of log\.q",
    ),
    log(
        "time as the sample index",
        "\n".join(
            ",".join([str(k), *ln.split(",")[1:]]) for k, ln in enumerate(MOVING.splitlines())
        ),
        r"the measured velocity \(log\.qd\) is 9\d\.\d times",
    ),
    Case(
        "qd and current columns swapped",
        {
            "r.toml": _sub(
                _sub(ROBOT_TEXT, "qd = [8, 9, 10, 11, 12, 13]", "qd = [14, 15, 16, 17, 18, 19]"),
                "current = [14, 15, 16, 17, 18, 19]",
                "current = [8, 9, 10, 11, 12, 13]",
            ),
            "log.csv": MOVING,
        },
        ("calibrate", "--robot", "{tmp}/r.toml", "{tmp}/log.csv", "--out", "{tmp}/out"),
        r"the measured velocity \(log\.qd\) is \S+ times the derivative of log\.q",
    ),
]
# what a careful tool accepts: a byte-order mark, CRLF line ends, a gzip file
ACCEPTED_LOGS = [
    ("BOM", "\ufeff" + STATIC),
    ("CRLF", STATIC.replace("\n", "\r\n")),
    ("gzip", gzip.compress(STATIC.encode())),
    ("trailing blank lines", STATIC + "\n\n"),
]

# ---------------------------------------------------------------------------- thresholds
TH_GOOD: dict[str, str] = {}  # filled by the fixture: a thresholds file from the static log


def thresholds(
    id: str, old: str, new: str | Callable[[re.Match], str], expect: str, command: str = "analyze"
) -> Case:
    """``old`` is a regex over the good thresholds file (one line: ``^…$`` anchors);
    ``command``: ``analyze`` or ``monitor``, which must refuse the same files."""

    def edit(text: str) -> str:
        out, count = re.subn(old, new, text, count=1, flags=re.M)
        assert count == 1, old
        return out

    common = ("--robot", "{tmp}/r.toml", "--thresholds", "{tmp}/th.toml", "{tmp}/log.csv")
    out = ("--out", "{tmp}/out") if command == "analyze" else ()
    return Case(
        f"{id} ({command})",
        {"r.toml": ROBOT_TEXT, "log.csv": PUSH},
        (command, *common, *out),
        expect,
        setup=lambda tmp: (tmp / "th.toml").write_text(edit(TH_GOOD["text"])),
    )


def _times_ten(m: re.Match) -> str:
    return f"{m.group(1)}{10 * float(m.group(2))!r},"


UNJUSTIFIED = [  # levels no contact-free residual gives: refused by both commands alike
    (
        "a[0] 1e300",
        r"^(a = \[)([^,]*),",
        r"\g<1>1e300,",
        r"collision level at rest is \d+e\+300 N·m, over joint 1",
    ),
    (
        "coulomb[0] × 10",
        r"^(coulomb = \[)([^,]*),",
        _times_ten,
        r"thresholds\.coulomb = .* not the robot's Coulomb",
    ),
    (
        "b[0] 1e6",
        r"^(b = \[)([^,]*),",
        r"\g<1>1e6,",
        r"joint 1 .*envelope reaches .* coverage\.r_max",
    ),
]


TH_CASES = [
    thresholds("th other robot", '^robot = "ur10e"', 'robot = "ur5"', r"robot = 'ur5' in th\.toml"),
    thresholds(
        "th other K", r"^observer_K = \[10\.0,", "observer_K = [20.0,", r"observer_K = .* differs"
    ),
    thresholds("th K missing", r"^observer_K = ", "old_K = ", r"unknown key old_K"),
    thresholds("th joints renamed", '"wrist_3_joint"', '"wrist_4_joint"', r"joints = .* th\.toml"),
    thresholds("th joints missing", r"^joints = ", "old_joints = ", r"unknown key old_joints"),
    thresholds("th 7 joints", r"^(a|b|c|coulomb) = \[", r"\g<0>1, ", r"thresholds\.b must have 7"),
    thresholds(
        "th a negative", r"^a = \[[^,]*,", "a = [-1.0,", r"thresholds\.a must be finite and >= 0"
    ),
    thresholds("th c nan", r"^c = \[[^,]*,", "c = [nan,", r"thresholds\.c\[0\] must be finite"),
    thresholds("th margin zero", r"^margin = .*$", "margin = 0.0", r"margin"),
    thresholds("th factor 1", r"^collision_factor = .*$", "collision_factor = 1.0", r"collision_f"),
    thresholds(
        "th hold 0",
        r"^hold_samples = .*$",
        "hold_samples = 0",
        r"hold_samples must be in 1\.\.1000000, got 0",
    ),
    thresholds(
        "th hold float", r"^hold_samples = .*$", "hold_samples = 2.5", r"must be an integer"
    ),
    thresholds("th no table", r"^\[thresholds\]", "[thresh]", r"unknown key thresh|missing table"),
    thresholds("th syntax", r"^\[thresholds\]", "[thresholds", r"th\.toml is not valid TOML"),
    thresholds("th beta nan", r"^beta = .*$", "beta = nan", r"thresholds\.beta must be finite"),
    *(
        thresholds(f"th unjustified {name}", old, new, expect, command)
        for name, old, new, expect in UNJUSTIFIED
        for command in ("analyze", "monitor")
    ),
]


# --------------------------------------------------------------------------------- CLI
def cli_case(
    id: str, argv: tuple[str, ...], expect: str, files=None, setup=None, outputs=("out",)
) -> Case:
    files = files if files is not None else {"r.toml": ROBOT_TEXT, "log.csv": STATIC}
    return Case(id, files, argv, expect, outputs=outputs, setup=setup)


CAL = ("calibrate", "--robot", "{tmp}/r.toml", "{tmp}/log.csv")


def labels_case(id: str, row: str, expect: str) -> Case:
    """``calibrate`` with the push log as contact log and a labels file of one ``row``:
    refused before the thresholds or the report are written."""
    argv = (*CAL, "--contact", "{tmp}/push.csv", "--labels", "{tmp}/L.csv", "--out",
            "{tmp}/th.toml", "--report", "{tmp}/out")  # fmt: skip
    files = {"r.toml": ROBOT_TEXT, "log.csv": STATIC, "push.csv": PUSH,
             "L.csv": f"file,start_s,end_s\n{row}\n"}  # fmt: skip
    return cli_case(id, argv, expect, files, outputs=("out", "th.toml"))


def _times(text: str, factor: float) -> str:
    """The log with its time column (the first) times ``factor``."""
    rows = [line.split(",") for line in text.splitlines()]
    return "\n".join(",".join([repr(float(r[0]) * factor), *r[1:]]) for r in rows) + "\n"


def _blocked(tmp: Path) -> None:
    """``ro`` is a file: nothing can be created below it (a read-only folder would not stop
    root, who runs CI)."""
    (tmp / "ro").write_text("a file")


BAG_ROBOT = (
    ROBOT_TEXT[: ROBOT_TEXT.index("[log]")]
    + '[log]\nformat = "rosbag"\ntopic = "/joint_states"\neffort = "current"\n\n'
    + ROBOT_TEXT[ROBOT_TEXT.index("[[links]]") :]
)


def _urdf(joints: list[tuple[str, str, str]], mesh: bool = False) -> str:
    """A small URDF: a base and ``link1..``, ``joints`` as (name, parent, child); link 2
    with a mesh that does not exist if ``mesh``."""
    links = sorted({c for _, p, c in joints} | {p for _, p, _ in joints} | {"base"})
    inertial = ('<inertial><origin xyz="0 0 0.1"/><mass value="1"/><inertia ixx="0.01" iyy="0.01"'
                ' izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>')  # fmt: skip
    shape = '<cylinder radius="0.03" length="0.2"/>'

    def collision(name: str) -> str:
        geometry = '<mesh filename="meshes/missing.stl"/>' if mesh and name == "link2" else shape
        return f'<collision><origin xyz="0 0 0.1"/><geometry>{geometry}</geometry></collision>'

    body = "".join(f'<link name="{n}">{inertial}{collision(n)}</link>' for n in links)
    body += "".join(
        f'<joint name="{j}" type="revolute"><parent link="{p}"/><child link="{c}"/><origin'
        ' xyz="0 0 0.2"/><axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="50"'
        ' velocity="3"/></joint>'
        for j, p, c in joints
    )
    return f'<robot name="arm">{body}</robot>'


CHAIN = [("j1", "base", "link1"), ("j2", "link1", "link2"), ("j3", "link2", "link3")]
NEW = ("scenario", "new", "--urdf", "{tmp}/arm.urdf", "--out", "{tmp}/out")

CLI_CASES = [
    cli_case(
        "bag that is a gzipped CSV",
        ("calibrate", "--robot", "{tmp}/r.toml", "{tmp}/log.bag", "--out", "{tmp}/out"),
        r"log\.bag: is not a readable ROS bag .*: it is gzip-compressed",
        {"r.toml": BAG_ROBOT, "log.bag": gzip.compress(STATIC.encode())},
    ),
    cli_case(
        "bag that is not UTF-8 text",
        ("calibrate", "--robot", "{tmp}/r.toml", "{tmp}/log.bag", "--out", "{tmp}/out"),
        r"log\.bag: is not a readable ROS bag",
        {"r.toml": BAG_ROBOT, "log.bag": STATIC.encode() + b"\xff\xfe"},
    ),
    cli_case(
        "URDF with no joint",
        NEW,
        r"arm\.urdf: has no joint left to move: the observer needs at least one revolute",
        {"arm.urdf": _urdf([]).replace('<link name="base">', '<link name="base">', 1)},
    ),
    cli_case(
        "URDF with a closed chain",
        NEW,
        r"link 'link1' is the child of two joints, 'j1' and 'j4': a closed chain",
        {"arm.urdf": _urdf([*CHAIN, ("j4", "link3", "link1")])},
    ),
    cli_case(
        "URDF with a missing mesh",
        NEW,
        r"^sensorless: error: arm\.urdf: .*meshes/missing\.stl",
        {"arm.urdf": _urdf(CHAIN, mesh=True)},
    ),
    cli_case("no command", (), r"required: command|the following arguments are required"),
    cli_case("unknown command", ("explode",), r"invalid choice: 'explode'"),
    cli_case("run missing --out", ("run", "{tmp}/r.toml"), r"--out"),
    cli_case("run no such file", ("run", "{tmp}/nope.toml", "--out", "{tmp}/out"), r"nope\.toml"),
    cli_case("run folder as scenario", ("run", "{tmp}", "--out", "{tmp}/out"), r"is a folder"),
    cli_case(
        "run seed negative",
        ("run", "{tmp}/s.toml", "--out", "{tmp}/out", "--seed", "-1"),
        r"--seed: expected an integer >= 0",
        {"s.toml": SHORT_PAPER},
    ),
    cli_case(
        "run seed text",
        ("run", "{tmp}/s.toml", "--out", "{tmp}/out", "--seed", "x"),
        r"--seed: expected an integer >= 0, got 'x'",
        {"s.toml": SHORT_PAPER},
    ),
    cli_case(
        "run out is the scenario",
        ("run", "{tmp}/s.toml", "--out", "{tmp}/s.toml"),
        r"--out .*s\.toml: is a file, expected a folder",
        {"s.toml": SHORT_PAPER},
    ),
    cli_case(
        "run out holds the scenario",
        ("run", "{tmp}/s.toml", "--out", "{tmp}"),
        r"holds the input",
        {"s.toml": SHORT_PAPER},
    ),
    cli_case(
        "run out below a file",
        ("run", "{tmp}/s.toml", "--out", "{tmp}/ro/out"),
        r"--out .*ro/out: cannot create the folder: (File exists|Not a directory)",
        {"s.toml": SHORT_PAPER},
        _blocked,
    ),
    cli_case("calibrate no logs", ("calibrate", "--robot", "{tmp}/r.toml", "--out", "x"), r"logs"),
    cli_case("calibrate out = log", (*CAL, "--out", "{tmp}/log.csv"), r"overwrite an input"),
    cli_case("calibrate out = robot", (*CAL, "--out", "{tmp}/r.toml"), r"overwrite an input"),
    cli_case("calibrate out folder", (*CAL, "--out", "{tmp}"), r"is a folder, expected a file"),
    cli_case("calibrate margin -1", (*CAL, "--out", "o", "--margin", "-1"), r"--margin: expected"),
    cli_case("calibrate margin nan", (*CAL, "--out", "o", "--margin", "nan"), r"--margin"),
    cli_case("calibrate margin text", (*CAL, "--out", "o", "--margin", "two"), r"--margin"),
    cli_case("calibrate factor 1", (*CAL, "--out", "o", "--collision-factor", "1"), r"> 1"),
    cli_case("calibrate factor inf", (*CAL, "--out", "o", "--collision-factor", "inf"), r"> 1"),
    cli_case(
        "calibrate report is a file",
        (*CAL, "--out", "{tmp}/out", "--report", "{tmp}/log.csv"),
        r"--report .*log\.csv: is a file",
    ),
    cli_case(
        "calibrate report holds inputs",
        (*CAL, "--out", "{tmp}/out", "--report", "{tmp}"),
        r"--report .*holds the input",
    ),
    cli_case(
        "calibrate out below a file",
        (*CAL, "--out", "{tmp}/ro/sub/th.toml"),
        r"cannot create its folder: (File exists|Not a directory)",
        setup=_blocked,
    ),
    cli_case(
        "calibrate holdout missing",
        (*CAL, "--out", "{tmp}/out", "--holdout", "{tmp}/none.csv"),
        r"cannot read .*none\.csv",
    ),
    cli_case(
        "calibrate robot missing",
        ("calibrate", "--robot", "{tmp}/none.toml", "{tmp}/log.csv", "--out", "{tmp}/out"),
        r"cannot read .*none\.toml",
    ),
    cli_case(
        "calibrate log is a folder",
        ("calibrate", "--robot", "{tmp}/r.toml", "{tmp}", "--out", "{tmp}/out"),
        r"is a folder, expected a file",
    ),
    cli_case(
        "calibrate robot is gzip",
        (*CAL, "--out", "{tmp}/out"),
        r"r\.toml: is gzip-compressed",
        {"r.toml": gzip.compress(ROBOT_TEXT.encode()), "log.csv": STATIC},
    ),
    cli_case(
        "scenario new no urdf",
        ("scenario", "new", "--urdf", "{tmp}/none.urdf", "--out", "{tmp}/out"),
        r"none\.urdf",
    ),
    cli_case(
        "scenario new speed 0",
        ("scenario", "new", "--urdf", "{tmp}/none.urdf", "--out", "o", "--speed", "0"),
        r"--speed: expected a number > 0",
    ),
    cli_case(
        "scenario new bad link",
        (
            "scenario",
            "new",
            "--urdf",
            str(ROOT / "src/sensorless/robots/planar_2r.urdf"),
            "--out",
            "{tmp}/out",
            "--link",
            "no_link",
        ),
        r"no_link",
    ),
    cli_case(
        "scenario new out is the urdf",
        ("scenario", "new", "--urdf", "{tmp}/r.toml", "--out", "{tmp}/r.toml"),
        r"--out .*r\.toml: would overwrite an input file",
    ),
    cli_case(
        "scenario new urdf is not XML",
        ("scenario", "new", "--urdf", "{tmp}/r.toml", "--out", "{tmp}/out"),
        r"--urdf .*r\.toml: r\.toml is not valid XML",
    ),
    cli_case(
        "scenario new out is some file",
        ("scenario", "new", "--urdf", "{tmp}/r.toml", "--out", "{tmp}/log.csv"),
        r"--out .*log\.csv: exists and is not a file this command wrote",
    ),
    cli_case(
        "calibrate out is the robot's URDF",
        ("calibrate", "--robot", "{tmp}/r2.toml", "{tmp}/log.csv", "--out", "{tmp}/arm.urdf"),
        r"--out .*arm\.urdf: would overwrite an input file",
        {
            "r2.toml": _sub(
                ROBOT_TEXT, f'urdf = "{(DATA / "ur10e.urdf").as_posix()}"', 'urdf = "arm.urdf"'
            ),
            "arm.urdf": (DATA / "ur10e.urdf").read_text(),
            "log.csv": STATIC,
        },
    ),
    cli_case(
        "calibrate out is another log",
        (*CAL, "--out", "{tmp}/other.csv"),
        r"--out .*other\.csv: exists and is not a file this command wrote",
        {"r.toml": ROBOT_TEXT, "log.csv": STATIC, "other.csv": STATIC},
    ),
    cli_case("calibrate out empty", (*CAL, "--out", ""), r"--out: empty path"),
    cli_case(
        "calibrate folds by day without meta",
        (*CAL, "--out", "{tmp}/out", "--folds", "day"),
        r"--folds day needs --meta",
    ),
    cli_case(
        "calibrate margin auto on one short log",
        (*CAL, "--out", "{tmp}/out", "--margin", "auto"),
        r"one calibration log makes 4 folds, blocks of time, each fitted on the other 3:"
        r" calibration needs at least 300 samples .* record a longer log",
    ),
    cli_case(
        "calibrate margin auto, motion types that cannot teach each other",
        (
            *CAL,
            "{tmp}/moving.csv",
            "--out",
            "{tmp}/out",
            "--margin",
            "auto",
            "--folds",
            "motion",
            "--meta",
            "{tmp}/meta.csv",
        ),
        r"--margin auto: no margin up to 4 gives joint \d's held-out folds \(by motion\) no false"
        r" alarm with any threshold model",
        {
            "r.toml": ROBOT_TEXT,
            "log.csv": STATIC,
            "moving.csv": MOVING,
            "meta.csv": "file,day,motion\nlog.csv,d1,static\nmoving.csv,d2,fourier\n",
        },
    ),
    cli_case(
        "calibrate meta without a row",
        (
            *CAL,
            "{tmp}/moving.csv",
            "--out",
            "{tmp}/out",
            "--folds",
            "day",
            "--meta",
            "{tmp}/meta.csv",
        ),
        r"--folds day needs --meta with a row for moving\.csv",
        {
            "r.toml": ROBOT_TEXT,
            "log.csv": STATIC,
            "moving.csv": MOVING,
            "meta.csv": "file,day,motion\nlog.csv,d1,static\n",
        },
    ),
    cli_case("calibrate margin word", (*CAL, "--out", "o", "--margin", "big"), r"--margin"),
    cli_case(
        "calibrate meta without folds",
        (*CAL, "--out", "{tmp}/out", "--meta", "{tmp}/meta.csv"),
        r"--meta .*meta\.csv: the day and motion of each log are read by --folds day",
        {"r.toml": ROBOT_TEXT, "log.csv": STATIC, "meta.csv": "file,day,motion\nlog.csv,d,s\n"},
    ),
    labels_case(
        "labels outside their log",
        "push.csv,1000,1001",
        r"L\.csv: the label of push\.csv at 1000–1001 s lies beyond the log's end \(18\.406 s\)",
    ),
    labels_case(
        "labels of another log only",
        "other.csv,1,2",
        r"L\.csv: names none of the logs it would score \(push\.csv\), only other\.csv",
    ),
    cli_case(
        "analyze out empty",
        (
            "analyze",
            "--robot",
            "{tmp}/r.toml",
            "--thresholds",
            "{tmp}/th.toml",
            "{tmp}/log.csv",
            "--out",
            "",
        ),
        r"--out: empty path",
        setup=lambda tmp: (tmp / "th.toml").write_text(TH_GOOD["text"]),
    ),
    cli_case(
        "analyze robot K bad before thresholds",
        (
            "analyze",
            "--robot",
            "{tmp}/r3.toml",
            "--thresholds",
            "{tmp}/th.toml",
            "{tmp}/log.csv",
            "--out",
            "{tmp}/out",
        ),
        r"observer\.K must be > 0",
        {
            "r3.toml": _sub(ROBOT_TEXT, "K = [10.0, 10.0,", "K = [0.0, 10.0,"),
            "log.csv": STATIC,
        },
        setup=lambda tmp: (tmp / "th.toml").write_text(TH_GOOD["text"]),
    ),
    cli_case(
        "analyze thresholds missing",
        (
            "analyze",
            "--robot",
            "{tmp}/r.toml",
            "--thresholds",
            "{tmp}/none.toml",
            "{tmp}/log.csv",
            "--out",
            "{tmp}/out",
        ),
        r"cannot read .*none\.toml",
    ),
    cli_case(
        "monitor log missing",
        ("monitor", "--robot", "{tmp}/r.toml", "--thresholds", "{tmp}/th.toml", "{tmp}/none.csv"),
        r"cannot read .*none\.csv: No such file",
        setup=lambda tmp: (tmp / "th.toml").write_text(TH_GOOD["text"]),
    ),
    cli_case(
        "monitor time in ms",
        ("monitor", "--robot", "{tmp}/r.toml", "--thresholds", "{tmp}/th.toml", "{tmp}/log.csv"),
        r"log\.csv: the measured velocity \(log\.qd\) is 1e\+03 times the derivative",
        {"r.toml": ROBOT_TEXT, "log.csv": _times(MOVING, 1000.0)},
        setup=lambda tmp: (tmp / "th.toml").write_text(TH_GOOD["text"]),
    ),
    cli_case(
        "monitor thresholds are the robot file",
        ("monitor", "--robot", "{tmp}/r.toml", "--thresholds", "{tmp}/r.toml", "{tmp}/log.csv"),
        r"unknown key friction in r\.toml",
    ),
]


# ------------------------------------------------------------------------------- studies
def study(id: str, body: str, expect: str, base: str | bytes = SHORT_PAPER) -> Case:
    """A study of ``base`` (written as b.toml) with ``body`` after its [study] table."""
    text = '[study]\nname = "s"\nbase = "b.toml"\n' + body
    return Case(id, {"st.toml": text, "b.toml": base}, ("study", "{tmp}/st.toml", "--out",
                "{tmp}/out", "--workers", "1"), expect)  # fmt: skip


def _gap(text: str) -> str:
    """The log with 3 s added to every time from row 500 on (a gap in the recording)."""
    rows = [line.split(",") for line in text.splitlines()]
    shifted = [[repr(float(r[0]) + (3.0 if i >= 499 else 0.0)), *r[1:]] for i, r in enumerate(rows)]
    return "\n".join(",".join(r) for r in shifted) + "\n"


MONITOR = ("monitor", "--robot", "{tmp}/r.toml", "--thresholds", "{tmp}/th.toml", "{tmp}/log.csv")
ANALYZE = ("analyze", "--robot", "{tmp}/r.toml", "--thresholds", "{tmp}/th.toml", "{tmp}/log.csv",
           "--out", "{tmp}/out")  # fmt: skip


def _good_th(tmp: Path) -> None:
    (tmp / "th.toml").write_text(TH_GOOD["text"])


REVIEW_CASES = [
    scenario(
        "duration 1e300",
        "duration = 0.2",
        "duration = 1e300",
        r"simulation\.duration \(1e\+300 s\)",
    ),
    *(
        Case(
            f"log time × 10 ({argv[0]})",
            {"r.toml": ROBOT_TEXT, "log.csv": _times(PUSH, 10)},
            argv,
            r"log\.csv: its median time step is 0\.1 s, but th\.toml was calibrated on logs of",
            setup=_good_th,
        )
        for argv in (MONITOR, ANALYZE)
    ),
    Case(
        "WARN monitor of a log with a gap",
        {"r.toml": ROBOT_TEXT, "log.csv": _gap(PUSH)},
        MONITOR,
        r"warning: time_gap: log\.csv: 3\.01 s between rows 499 and 500",
        code=0,
        outputs=(),
        setup=_good_th,
    ),
    thresholds("th no coverage", r"^\[coverage\]", "[old_coverage]", r"unknown key old_coverage"),
    Case(
        "log is a device",
        {"r.toml": ROBOT_TEXT},
        ("calibrate", "--robot", "{tmp}/r.toml", "/dev/zero", "--out", "{tmp}/out"),
        r"/dev/zero: is not a regular file",
    ),
    Case(
        "robot file a symbolic-link loop",
        {},
        ("monitor", "--robot", "{tmp}/loop.toml", "--thresholds", "{tmp}/th.toml", "{tmp}/l.csv"),
        r"loop\.toml: cannot be resolved",
        outputs=(),
        setup=lambda tmp: (tmp / "loop.toml").symlink_to(tmp / "loop.toml"),
    ),
    Case(
        "scenario new refused leaves no folder",
        {"arm.urdf": _urdf([])},
        ("scenario", "new", "--urdf", "{tmp}/arm.urdf", "--out", "{tmp}/a/b/x.toml"),
        r"has no joint left to move",
        outputs=("a",),
    ),
    Case(
        "calibrate refused leaves no folder",
        {"r.toml": ROBOT_TEXT, "log.csv": ""},
        ("calibrate", "--robot", "{tmp}/r.toml", "{tmp}/log.csv", "--out", "{tmp}/a/b/th.toml"),
        r"needs at least 2 rows",
        outputs=("a",),
    ),
]

STUDY_CASES = [
    study(
        "study key typo", '[grid]\n"simulation.durration" = [1.0]', r"unknown key simulation\.durr"
    ),
    study("study random key", '[grid]\n"sensors.sed" = [1, 2]', r"2 of 2 runs .*sensors\.sed"),
    study("study value text", '[grid]\n"simulation.duration" = ["one second"]', r"must be a num"),
    study("study varies the name", '[grid]\n"name" = [false, 0]', r"study key 'name': each run"),
    study("study key is a table", '[grid]\n"simulation" = [1.0]', r"'simulation' names a table"),
    study(
        "study base negative friction",
        '[grid]\n"sensors.seed" = [1]',
        r"study\.base .*plant\.friction\.viscous, \.coulomb and \.load must be >= 0",
        SHORT_PAPER + "\n[plant.friction]\nviscous = [-1.0, 0.0]\ncoulomb = [0.0, 0.0]\n",
    ),
    study(
        "study base with the plant's old friction key",
        '[grid]\n"sensors.seed" = [1]',
        r"plant\.viscous_friction is now plant\.friction\.viscous",
        SHORT_PAPER.replace("[plant]", "[plant]\nviscous_friction = [0.0, 0.0]"),
    ),
    study(
        "study K of 3 for 2 joints",
        '[grid]\n"observer.K" = [[50.0, 50.0], [50.0, 50.0, 50.0]]\n"sensors.seed" = [1, 2, 3]',
        r"3 of 6 runs cannot be built, so none was run; .*observer\.K = \[50\.0, 50\.0, 50\.0\]",
    ),
    study(
        "study low above high",
        '[random]\n"sensors.seed" = { dist = "integers", low = 9, high = 2 }',
        r"random\.sensors\.seed: dist = 'integers' needs low < high \(exclusive\)",
    ),
    study(
        "study std negative",
        '[random]\n"plant.payload.mass" = { dist = "normal", mean = 0.1, std = -5 }',
        r"random\.plant\.payload\.mass\.std must be >= 0, got -5",
    ),
    study(
        "study uniform of strings",
        '[random]\n"plant.payload.mass" = { dist = "uniform", low = "a", high = "b" }',
        r"random\.plant\.payload\.mass\.low must be a finite number, got 'a'",
    ),
    Case(
        "study file not UTF-8",
        {"st.toml": b"\xff\xfe[study]", "b.toml": SHORT_PAPER},
        ("study", "{tmp}/st.toml", "--out", "{tmp}/out"),
        r"st\.toml: is not UTF-8 text \(byte 0xff",
    ),
    study(
        "study of 1e12 runs",
        'runs = 1000000000000\n[grid]\n"sensors.seed" = [1]\n[random]\n"plant.payload.mass" = '
        '{ dist = "uniform", low = 0, high = 1 }',
        r"1e\+12 runs .*at most 1,000,000",
    ),
    Case(
        "study base a symbolic-link loop",
        {"st.toml": '[study]\nname = "s"\nbase = "loop.toml"\n'},
        ("study", "{tmp}/st.toml", "--out", "{tmp}/out"),
        r"study\.base 'loop\.toml': cannot be resolved",
        setup=lambda tmp: (tmp / "loop.toml").symlink_to(tmp / "loop.toml"),
    ),
    study(
        "study base not TOML", '[grid]\n"sensors.seed" = [1]', r"b\.toml is not valid TOML", "[x"
    ),
]

CASES = SCENARIO_CASES + ROBOT_CASES + LOG_CASES + TH_CASES + CLI_CASES + STUDY_CASES + REVIEW_CASES


@pytest.fixture(scope="module", autouse=True)
def good_thresholds(tmp_path_factory) -> None:
    tmp = tmp_path_factory.mktemp("th")
    (tmp / "r.toml").write_text(ROBOT_TEXT)
    (tmp / "log.csv").write_text(STATIC)
    code = cli.main(["calibrate", "--robot", str(tmp / "r.toml"), str(tmp / "log.csv"),
                     "--out", str(tmp / "th.toml")])  # fmt: skip
    assert code == 0
    TH_GOOD["text"] = (tmp / "th.toml").read_text()


def _run(case: Case, tmp: Path, capsys) -> tuple[int, str]:
    for name, content in case.files.items():
        path = tmp / name
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content, encoding="utf-8", newline="")
    if case.setup is not None:
        case.setup(tmp)
    before = {p: p.read_bytes() for p in tmp.rglob("*") if p.is_file()}
    argv = [a.replace("{tmp}", str(tmp)) for a in case.argv]
    try:
        code = cli.main(argv)
    except SystemExit as exc:  # argparse: usage and one error line, exit 2
        code = int(exc.code or 0)
    err = capsys.readouterr().err
    after = {p: p.read_bytes() for p in tmp.rglob("*") if p.is_file() and p in before}
    assert after == before, "an input file was changed"
    return code, err


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input_is_refused_clearly(case: Case, tmp_path: Path, capsys) -> None:
    code, err = _run(case, tmp_path, capsys)
    assert "Traceback" not in err and "internal error" not in err, err
    assert code == case.code, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    if case.code == 0:  # a warning case: the named warning among the printed ones
        assert any(re.search(case.expect, ln) for ln in lines if "warning:" in ln), err
        return
    error_lines = [ln for ln in lines if "error:" in ln]
    assert len(error_lines) == 1, err
    assert re.search(case.expect, error_lines[0]), error_lines[0]
    for name in case.outputs:
        assert not (tmp_path / name).exists(), f"{name} was written"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")], "staging left behind"


@pytest.mark.parametrize(("name", "content"), ACCEPTED_LOGS, ids=[n for n, _ in ACCEPTED_LOGS])
def test_what_a_careful_tool_accepts(name: str, content, tmp_path: Path, capsys) -> None:
    case = log(name, content, "", code=0)
    code, err = _run(case, tmp_path, capsys)
    assert code == 0, err
    assert (tmp_path / "out").read_text().startswith("# sensorless calibrate")


def test_a_glitch_in_an_analyzed_log_is_reported_as_a_fault(tmp_path: Path, capsys) -> None:
    lines = PUSH.splitlines()
    cells = lines[299].split(",")
    cells[15] = "1e300"
    lines[299] = ",".join(cells)
    (tmp_path / "th.toml").write_text(TH_GOOD["text"])
    case = Case(
        "glitch",
        {"r.toml": ROBOT_TEXT, "log.csv": "\n".join(lines) + "\n"},
        ("analyze", "--robot", "{tmp}/r.toml", "--thresholds", "{tmp}/th.toml", "{tmp}/log.csv",
         "--out", "{tmp}/out"),
        "",
        code=0,
    )  # fmt: skip
    code, err = _run(case, tmp_path, capsys)
    assert code == 0, err
    assert re.search(r"warning: sensor_fault: 1 sample\(s\) .* row 300: tau\[3\]", err), err
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["sensor_fault_count"] == 1


# ------------------------------------------------------------------- the per-sample Python API
def _api_cases() -> list[tuple[str, Callable[[], object], type[Exception], str]]:
    import math

    import numpy as np

    from sensorless.core.control import ComputedTorqueController, HybridGains
    from sensorless.core.detection import ConstantLevels
    from sensorless.core.faults import SensorFault, SensorLimits
    from sensorless.core.filters import LowPass, SlidingMax
    from sensorless.core.monitor import CollisionMonitor
    from sensorless.core.observer import MomentumObserver, run_observer
    from sensorless.core.pinocchio_model import PinocchioModel
    from sensorless.core.planar2r import Planar2R, Planar2RParams
    from sensorless.core.supervisor import Supervisor, SupervisorConfig
    from sensorless.core.thresholds import StateLevels, StateThresholds
    from sensorless.core.trajectory import StraightPath
    from sensorless.robots import PLANAR_2R_URDF

    M, z = Planar2R(), np.zeros(2)
    th2 = StateThresholds(a=(1.0, 1.0), b=(1.0, 1.0), c=(1.0, 1.0), coulomb=(1.0, 1.0))

    def mon(**kw):
        return CollisionMonitor(M, 50.0, ConstantLevels(0.1, 2), 1e-3, **kw)

    V, R = ValueError, RuntimeError
    from sensorless.core.batch import residual_batch
    from sensorless.core.detection import isolate_link

    ur10e = PinocchioModel(DATA / "ur10e.urdf")
    t3, q3 = np.arange(3) * 2e-3, np.zeros((3, 6))
    return [
        ("isolate nan", lambda: isolate_link([math.nan, 1.0], [0.1, 0.1]), V, r"r must be finite"),
        (
            "isolate shapes",
            lambda: isolate_link([1.0, 1.0, 1.0], [0.1, 0.1]),
            V,
            r"r and thresholds must both have shape \(n,\), got \(3,\) and \(2,\)",
        ),
        (
            "isolate threshold 0",
            lambda: isolate_link([1.0, 1.0], [0.0, 0.1]),
            V,
            r"thresholds must be > 0",
        ),
        (
            "residual_batch qd 1e200",
            lambda: residual_batch(ur10e, 10.0, t3, q3, np.full((3, 6), 1e200), q3),
            V,
            r"the residual overflows at row \d",
        ),
        ("2R M of 3 angles", lambda: Planar2R().M(np.zeros(3)), V, r"q must have shape \(2,\)"),
        ("2R g of a scalar", lambda: Planar2R().g(0.0), V, r"q must have shape \(2,\), got 0\.0"),
        (
            "URDF alpha of 2 for 6",
            lambda: ur10e.alpha([0.0] * 6, [0.0, 0.0]),
            V,
            r"qd must have shape \(6,\)",
        ),
        ("observer K < 0", lambda: MomentumObserver(M, -1.0), V, r"K must be > 0"),
        ("observer K nan", lambda: MomentumObserver(M, math.nan), V, r"K must be finite"),
        ("observer K 3", lambda: MomentumObserver(M, [1.0, 2, 3]), V, r"K must have shape \(2,\)"),
        ("observer no reset", lambda: MomentumObserver(M, 50.0).update(0.1, z, z, z), R, "reset"),
        (
            "observer nan",
            lambda: (
                o := MomentumObserver(M, 50.0),
                o.reset(0, z, z),
                o.update(1, z, z, [0, math.nan]),
            ),
            V,
            r"tau_prev must be finite",
        ),
        (
            "observer t inf",
            lambda: (o := MomentumObserver(M, 50.0), o.reset(0, z, z), o.update(math.inf, z, z, z)),
            V,
            r"t must be a finite number \[s\], got inf",
        ),
        (
            "observer reset t nan",
            lambda: MomentumObserver(M, 50.0).reset(math.nan, z, z),
            V,
            r"t must be a finite number",
        ),
        ("observer K None", lambda: MomentumObserver(M, None), V, r"K must be finite"),
        ("observer K text", lambda: MomentumObserver(M, "fast"), V, r"K must be 2 numbers > 0"),
        (
            "recover at nan",
            lambda: (m := mon(), m.step(0, z, z, [math.nan, 0]), m.recover(math.nan)),
            V,
            r"t must be a finite number",
        ),
        (
            "recover before the latch",
            lambda: (
                m := mon(),
                m.step(1.0, z, z, z),
                m.step(2.0, z, z, [math.nan, 0]),
                m.recover(-5.0),
            ),
            V,
            r"recover at t = -5\.0 s, before the latch at 2\.0 s",
        ),
        (
            "recover reason",
            lambda: (m := mon(), m.step(0, z, z, [math.nan, 0]), m.recover(1.0, 123)),
            V,
            r"reason must be a string",
        ),
        ("threshold n 0", lambda: ConstantLevels(0.1, 0), V, r"n must be an integer >= 1"),
        ("threshold n bool", lambda: ConstantLevels(0.1, True), V, r"n must be an integer"),
        ("threshold 0", lambda: ConstantLevels(0.0, 2), V, r"thresholds must be > 0"),
        ("threshold nan", lambda: ConstantLevels(math.nan, 2), V, r"must be finite"),
        ("threshold factor", lambda: ConstantLevels(0.1, 2, 0.5), V, r"collision_factor"),
        ("threshold n", lambda: ConstantLevels([0.1] * 3, 2), V, r"shape \(2,\), got \(3,\)"),
        (
            "threshold t nan",
            lambda: ConstantLevels(0.1, 2).level(math.nan, z),
            SensorFault,
            "t =",
        ),
        (
            "monitor period 0",
            lambda: CollisionMonitor(M, 50.0, ConstantLevels(0.1, 2), 0.0),
            V,
            "period",
        ),
        (
            "monitor n",
            lambda: CollisionMonitor(M, 50.0, ConstantLevels(0.1, 3), 1e-3),
            V,
            r"3 joints",
        ),
        (
            "monitor K 0",
            lambda: CollisionMonitor(M, 0.0, ConstantLevels(0.1, 2), 1e-3),
            V,
            r"K must",
        ),
        ("monitor filter", lambda: mon(residual_filter=-1.0), V, r"residual_filter must be >= 0"),
        ("monitor arming", lambda: mon(arming_delay=math.inf), V, r"arming_delay"),
        ("monitor merge gap", lambda: mon(merge_gap=math.nan), V, r"merge_gap"),
        (
            "monitor limits n",
            lambda: mon(limits=SensorLimits(-np.ones(3), np.ones(3), np.ones(3), np.ones(3))),
            V,
            r"limits have 3 joints",
        ),
        (
            "monitor scalar q",
            lambda: mon().step(0.0, 0.5, z, z),
            V,
            r"q must have shape \(2,\), got 0\.5",
        ),
        (
            "monitor None qd",
            lambda: mon().step(0.0, z, None, z),
            V,
            r"qd must have shape \(2,\), got None",
        ),
        ("monitor text t", lambda: mon().step("a", z, z, z), V, r"t must be a number"),
        ("monitor bool t", lambda: mon().step(True, z, z, z), V, r"t must be a number"),
        (
            "monitor 2-D tau",
            lambda: mon().step(0.0, z, z, np.zeros((2, 2))),
            V,
            r"tau_applied must",
        ),
        ("monitor no controller", lambda: mon().step(0.0, z, z, z).command(), R, r"no controller"),
        (
            "state th length",
            lambda: StateThresholds(a=(1.0,), b=(1.0, 2.0), c=(1.0,), coulomb=(1.0,)),
            V,
            "b must",
        ),
        (
            "state th negative",
            lambda: StateThresholds(a=(-1.0,), b=(1.0,), c=(1.0,), coulomb=(1.0,)),
            V,
            ">= 0",
        ),
        (
            "state th factor",
            lambda: StateThresholds(
                a=(1.0,), b=(1.0,), c=(1.0,), coulomb=(1.0,), collision_factor=1.0
            ),
            V,
            "> 1",
        ),
        (
            "state th hold",
            lambda: StateThresholds(a=(1.0,), b=(1.0,), c=(1.0,), coulomb=(1.0,), hold_samples=0),
            V,
            "hold",
        ),
        (
            "two-level scalar",
            lambda: StateLevels(th2).level(0.0, 0.5),
            V,
            r"qd must have shape",
        ),
        (
            "two-level nan",
            lambda: StateLevels(th2).level(0.0, np.array([math.nan, 0.0])),
            SensorFault,
            r"qd\[1\] = nan",
        ),
        (
            "two-level inf t",
            lambda: StateLevels(th2).level(math.inf, z),
            SensorFault,
            r"t = inf",
        ),
        ("lowpass tau < 0", lambda: LowPass(1e-3, -1.0), V, r"tau must be >= 0"),
        ("lowpass period 0", lambda: LowPass(0.0, 0.1), V, r"period must be > 0"),
        ("slidingmax 0", lambda: SlidingMax(0, (2,)), V, r"window must be an integer >= 1"),
        (
            "supervisor period",
            lambda: Supervisor(SupervisorConfig(0.01, 0.1), 2, 0.0),
            V,
            r"period",
        ),
        ("supervisor v_thres", lambda: SupervisorConfig(-0.01, 0.1), V, r"v_thres must be > 0"),
        ("CT gains", lambda: ComputedTorqueController(M, -1.0, 1.0, z), V, r"Kp must be > 0"),
        ("CT goal", lambda: ComputedTorqueController(M, 1.0, 1.0, np.zeros(3)), V, r"shape \(2,\)"),
        (
            "path nan",
            lambda: StraightPath(z, np.array([math.nan, 0.0])),
            V,
            r"q_goal must be finite",
        ),
        ("path length", lambda: StraightPath(z, np.zeros(3)), V, r"shape"),
        ("hybrid gains", lambda: HybridGains(-2.0, 1.0, 0.01, 0.1, 0.005), V, r"K_Ps must be > 0"),
        ("2R mass", lambda: Planar2R(Planar2RParams(m1=-1.0)), V, r"m1 must be > 0"),
        (
            "log t",
            lambda: run_observer(
                M, 50.0, [0.0, 0.0], np.zeros((2, 2)), np.zeros((2, 2)), np.zeros((2, 2))
            ),
            V,
            r"t\[1\] = 0\.0 s after 0\.0 s",
        ),
        (
            "log nan",
            lambda: run_observer(
                M, 50.0, [0.0, 1e-3], np.full((2, 2), np.nan), np.zeros((2, 2)), np.zeros((2, 2))
            ),
            V,
            r"q is not finite at row 0",
        ),
        (
            "log shape",
            lambda: run_observer(
                M, 50.0, [0.0, 1e-3], np.zeros((2, 3)), np.zeros((2, 2)), np.zeros((2, 2))
            ),
            V,
            r"q must have shape \(2, 2\)",
        ),
        (
            "limits order",
            lambda: SensorLimits(np.ones(2), z, np.ones(2), np.ones(2)),
            V,
            r"q_max must be > q_min",
        ),
        (
            "URDF missing",
            lambda: PinocchioModel("/nowhere.urdf"),
            FileNotFoundError,
            r"/nowhere\.urdf",
        ),
        (
            "URDF gravity",
            lambda: PinocchioModel(PLANAR_2R_URDF, gravity=(0.0, 0.0)),
            V,
            r"gravity must be 3",
        ),
        (
            "URDF locked",
            lambda: PinocchioModel(PLANAR_2R_URDF, {"nope": 0.0}),
            V,
            r"'nope' is not in",
        ),
        (
            "URDF armature",
            lambda: PinocchioModel(PLANAR_2R_URDF, armature=[-1.0, 0.0]),
            V,
            r"armature",
        ),
    ]


API_CASES = _api_cases()


@pytest.mark.parametrize(
    ("name", "call", "kind", "message"), API_CASES, ids=[c[0] for c in API_CASES]
)
def test_bad_api_call_raises_the_documented_error(name, call, kind, message) -> None:
    with pytest.raises(kind, match=message):
        call()


def test_a_model_takes_lists_as_it_takes_arrays() -> None:
    """Python lists are what a user types: the Pinocchio model converts them (Boost.Python
    would raise an ArgumentError), with the array's result."""
    import numpy as np

    from sensorless.core.pinocchio_model import PinocchioModel

    model = PinocchioModel(DATA / "ur10e.urdf")
    q, qd = [0.1, -1.2, 0.5, 0.3, 0.2, 0.1], [0.2, 0.1, -0.3, 0.0, 0.4, 0.1]
    np.testing.assert_array_equal(model.alpha(q, qd), model.alpha(np.array(q), np.array(qd)))
    np.testing.assert_array_equal(model.M(q), model.M(np.array(q)))


def test_the_catalogue_counts() -> None:
    assert len(CASES) + len(ACCEPTED_LOGS) + len(API_CASES) >= 200
