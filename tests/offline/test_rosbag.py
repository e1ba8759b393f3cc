"""ROS bags as logs: the same known trajectory back from ROS 1, ROS 2 sqlite3, ROS 2 mcap
(folder and single file), joints matched by name, and errors that name message and joint."""

from __future__ import annotations

import re
import sqlite3
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("rosbags")

from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore

from sensorless.offline.jointlog import LogError
from sensorless.offline.rosbag import read_bag

URDF = ("shoulder", "elbow", "wrist")  # the model's unlocked joints, in model order
ORDERS = (  # how the driver lists them: shuffled, with a gripper, not the same every message
    ("wrist", "gripper", "shoulder", "elbow"),
    ("elbow", "shoulder", "gripper", "wrist"),
)
AMPLITUDE = np.array([0.5, -0.3, 0.2])
OMEGA = 2 * np.pi * 0.7
EPOCH_NS = 1_700_000_000 * 10**9  # stamps near today's epoch: no precision may be lost to it
N = 50  # 0.5 s at 100 Hz
JOINT_STATE = "sensor_msgs/msg/JointState"
KINDS = ("sqlite3", "mcap", "mcap-file", "ros1")

Msg = dict[str, Any]


def _trajectory(n: int = N) -> tuple[np.ndarray, ...]:
    """Exact ``t`` (n,), ``q``, ``qd``, ``effort`` (n, 3) in URDF order at 100 Hz."""
    t = np.arange(n) / 100.0
    q = AMPLITUDE * np.sin(OMEGA * t[:, None])
    qd = AMPLITUDE * OMEGA * np.cos(OMEGA * t[:, None])
    effort = 10.0 * q + np.array([1.0, 2.0, 3.0])
    return t, q, qd, effort


def _messages(n: int = N) -> list[Msg]:
    """The trajectory as JointState fields, stamped from EPOCH_NS, received 1-2 ms later."""
    _, q, qd, effort = _trajectory(n)
    out = []
    for k in range(n):
        names = ORDERS[k % 2]

        def pick(row: np.ndarray, gripper: float, names: tuple[str, ...] = names) -> Any:
            return np.array([row[URDF.index(j)] if j in URDF else gripper for j in names])

        stamp = EPOCH_NS + k * 10_000_000
        out.append(
            {
                "stamp": stamp,
                "received": stamp + 1_000_000 + (k % 3) * 300_000,
                "names": list(names),
                "position": pick(q[k], 0.04),
                "velocity": pick(qd[k], 0.0),
                "effort": pick(effort[k], 5.0),
            }
        )
    return out


def _serialize(ts: Any, kind: str, m: Msg) -> bytes:
    types = ts.types
    header: dict[str, Any] = {"frame_id": ""}
    if "seq" in types["std_msgs/msg/Header"].__dataclass_fields__:
        header["seq"] = 0
    sec, nanosec = divmod(m["stamp"], 10**9)
    msg = types[JOINT_STATE](
        header=types["std_msgs/msg/Header"](
            stamp=types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec), **header
        ),
        name=m["names"],
        position=np.asarray(m["position"], dtype=float),
        velocity=np.asarray(m["velocity"], dtype=float),
        effort=np.asarray(m["effort"], dtype=float),
    )
    if kind == "ros1":
        return bytes(ts.serialize_ros1(msg, JOINT_STATE))
    return bytes(ts.serialize_cdr(msg, JOINT_STATE))


def _write(tmp_path: Path, kind: str, msgs: list[Msg | bytes]) -> Path:
    """A bag of ``kind`` with ``msgs`` on /joint_states (a ``bytes`` entry is written as is)
    and one std_msgs/String on /operator_notes; returns what read_bag is to open."""
    ts = get_typestore(Stores.ROS1_NOETIC if kind == "ros1" else Stores.ROS2_HUMBLE)
    string = ts.types["std_msgs/msg/String"](data="start")
    writer: Any
    if kind == "ros1":
        path = tmp_path / "run.bag"
        writer = Writer1(path)
    else:
        plugin = StoragePlugin.SQLITE3 if kind == "sqlite3" else StoragePlugin.MCAP
        path = tmp_path / "run"
        writer = Writer2(path, version=9, storage_plugin=plugin)
    with writer:
        notes = writer.add_connection("/operator_notes", "std_msgs/msg/String", typestore=ts)
        conn = writer.add_connection("/joint_states", JOINT_STATE, typestore=ts)
        raw = ts.serialize_ros1 if kind == "ros1" else ts.serialize_cdr
        writer.write(notes, EPOCH_NS, bytes(raw(string, "std_msgs/msg/String")))
        for k, m in enumerate(msgs):
            data = m if isinstance(m, bytes) else _serialize(ts, kind, m)
            when = EPOCH_NS + 10_000_000 * k + 1 if isinstance(m, bytes) else m["received"]
            writer.write(conn, when, data)
    if kind == "mcap-file":
        (path,) = path.glob("*.mcap")
    return path


@pytest.mark.parametrize("kind", KINDS)
def test_known_trajectory_back_in_urdf_order(tmp_path: Path, kind: str) -> None:
    t, q, qd, effort = _trajectory()
    path = _write(tmp_path, kind, list(_messages()))
    log = read_bag(path, "/joint_states", URDF)
    assert log.path == path and log.first_row == 1
    assert log.qd_measured and not log.effort_is_current
    assert log.t.shape == (N,) and log.q.shape == log.qd.shape == log.effort.shape == (N, 3)
    np.testing.assert_allclose(log.t, t, rtol=0, atol=1e-15)  # stamps, not receive times
    np.testing.assert_array_equal(log.q, q)
    np.testing.assert_array_equal(log.qd, qd)
    np.testing.assert_array_equal(log.effort, effort)


def test_joint_subset_and_order_are_the_callers(tmp_path: Path) -> None:
    _, q, _, effort = _trajectory()
    log = read_bag(
        _write(tmp_path, "mcap", list(_messages())),
        "/joint_states",
        ["wrist", "shoulder"],
        effort_is_current=True,
    )
    np.testing.assert_array_equal(log.q, q[:, [2, 0]])
    np.testing.assert_array_equal(log.effort, effort[:, [2, 0]])
    assert log.effort_is_current


@pytest.mark.parametrize("kind", ["mcap", "ros1"])
def test_no_velocities_are_differentiated_over_the_real_steps(tmp_path: Path, kind: str) -> None:
    stamps_s = np.array([0.0, 0.01, 0.022, 0.032, 0.05])
    msgs = _messages(len(stamps_s))
    for m, s in zip(msgs, stamps_s, strict=True):
        m["stamp"] = EPOCH_NS + round(s * 1e9)
        m["velocity"] = []
        # q̇ = t: the backward difference over the real steps is exact at midpoints
        m["position"] = np.full(4, 0.5 * s**2)
    log = read_bag(_write(tmp_path, kind, list(msgs)), "/joint_states", URDF)
    assert not log.qd_measured
    np.testing.assert_allclose(log.t, stamps_s, rtol=0, atol=1e-15)
    mid = 0.5 * (stamps_s[1:] + stamps_s[:-1])
    for j in range(3):
        np.testing.assert_allclose(log.qd[1:, j], mid, rtol=1e-9)
    np.testing.assert_array_equal(log.qd[0], log.qd[1])


def test_all_stamps_zero_falls_back_to_receive_times(tmp_path: Path) -> None:
    msgs = _messages(5)
    for m in msgs:
        m["stamp"] = 0
    log = read_bag(_write(tmp_path, "mcap", list(msgs)), "/joint_states", URDF)
    received = np.array([m["received"] - msgs[0]["received"] for m in msgs]) / 1e9
    np.testing.assert_allclose(log.t, received, rtol=0, atol=1e-15)


def test_non_finite_value_of_an_ignored_joint_is_ignored(tmp_path: Path) -> None:
    msgs = _messages(5)
    msgs[2]["effort"][list(msgs[2]["names"]).index("gripper")] = np.nan
    log = read_bag(_write(tmp_path, "mcap", list(msgs)), "/joint_states", URDF)
    assert np.all(np.isfinite(log.effort))


def test_bag_without_message_definitions_reads_with_stock_types(tmp_path: Path) -> None:
    """A ROS 2 Humble sqlite3 bag stores no definitions: the stock type store reads it, also
    when only the other topics have theirs."""
    _, q, _, _ = _trajectory()
    path = _write(tmp_path, "sqlite3", list(_messages()))
    for where in (f" WHERE topic_type = '{JOINT_STATE}'", ""):
        with sqlite3.connect(next(path.glob("*.db3"))) as db:
            db.execute(f"DELETE FROM message_definitions{where}")
        db.close()
        np.testing.assert_array_equal(read_bag(path, "/joint_states", URDF).q, q)


STAMP3 = r"\(stamp 1700000000\.020000000 s\)"


def _set(k: int, **fields: Any) -> Any:
    def edit(msgs: list[Msg]) -> None:
        msgs[k].update(fields)

    return edit


def _set_value(k: int, field: str, joint: str, value: float) -> Any:
    def edit(msgs: list[Msg]) -> None:
        msgs[k][field][msgs[k]["names"].index(joint)] = value

    return edit


def _no_velocity(*ks: int) -> Any:
    def edit(msgs: list[Msg]) -> None:
        for k in ks:
            msgs[k]["velocity"] = []

    return edit


def _edits(*edits: Any) -> Any:
    def edit(msgs: list[Msg]) -> None:
        for e in edits:
            e(msgs)

    return edit


BAD_MESSAGES = {
    "missing joint": (
        _set(2, names=["wrist", "gripper", "shoulder", "forearm"]),
        rf"^run: message 3 {STAMP3}: joint 'elbow' is missing \(the message has 'wrist',"
        r" 'gripper', 'shoulder', 'forearm'\)",
    ),
    "joint twice": (
        _set(2, names=["wrist", "elbow", "shoulder", "elbow"]),
        rf"message 3 {STAMP3}: joint 'elbow' is listed twice",
    ),
    "same stamp": (
        _set(3, stamp=EPOCH_NS + 20_000_000),
        r"message 4: header stamp 1700000000\.020000000 s does not increase \(message 3:"
        r" 1700000000\.020000000 s\)",
    ),
    "earlier stamp": (
        _set(3, stamp=EPOCH_NS + 5_000_000),
        r"message 4: header stamp 1700000000\.005000000 s does not increase \(message 3:"
        r" 1700000000\.020000000 s\)",
    ),
    "one stamp zero": (
        _set(0, stamp=0),
        r"message 1 on '/joint_states' has a zero header stamp while message 2 has"
        r" 1700000000\.010000000 s; stamp every message or none",
    ),
    "nan effort": (
        _set_value(2, "effort", "elbow", np.nan),
        rf"message 3 {STAMP3}, joint 'elbow': effort is nan \(not finite\)",
    ),
    "inf position": (
        _set_value(2, "position", "wrist", np.inf),
        rf"message 3 {STAMP3}, joint 'wrist': position is inf \(not finite\)",
    ),
    "nan velocity": (
        _set_value(2, "velocity", "shoulder", np.nan),
        rf"message 3 {STAMP3}, joint 'shoulder': velocity is nan \(not finite\)",
    ),
    "earliest non-finite": (
        _edits(
            _set_value(4, "position", "wrist", np.inf), _set_value(2, "effort", "elbow", np.nan)
        ),
        rf"message 3 {STAMP3}, joint 'elbow': effort is nan",
    ),
    "velocity in some": (
        _no_velocity(2),
        rf"message 3 {STAMP3} has no velocity while message 1 has; give velocities in every"
        " message or in none",
    ),
    "velocity only later": (
        _no_velocity(0),
        r"message 2 \(stamp 1700000000\.010000000 s\) has velocities while message 1 has none",
    ),
    "no effort": (
        _set(2, effort=[]),
        rf"message 3 {STAMP3}: no effort values for 4 joint names",
    ),
    "short position": (
        _set(2, position=[0.1, 0.2, 0.3]),
        rf"message 3 {STAMP3}: 3 position values for 4 joint names",
    ),
    "long velocity": (
        _set(2, velocity=[0.0] * 5),
        rf"message 3 {STAMP3}: 5 velocity values for 4 joint names",
    ),
}


@pytest.mark.parametrize("case", list(BAD_MESSAGES))
def test_bad_messages_name_message_stamp_and_joint(tmp_path: Path, case: str) -> None:
    """On mcap only: the checks come after decoding, the same for every storage (sqlite3 bags
    are slow to write, and ROS 1 decoding is covered above)."""
    edit, message = BAD_MESSAGES[case]
    msgs = _messages(6)
    edit(msgs)
    path = _write(tmp_path, "mcap", list(msgs))
    with pytest.raises(LogError, match=message) as err:
        read_bag(path, "/joint_states", URDF)
    assert "\n" not in str(err.value) and str(err.value).startswith(path.name)


def test_zero_stamps_name_receive_times(tmp_path: Path) -> None:
    msgs = _messages(4)
    for m in msgs:
        m["stamp"] = 0
    msgs[2]["received"] = msgs[1]["received"]
    with pytest.raises(LogError, match=r"message 3: receive time \(all header stamps are zero\)"):
        read_bag(_write(tmp_path, "mcap", list(msgs)), "/joint_states", URDF)


def test_undecodable_message(tmp_path: Path) -> None:
    msgs: list[Msg | bytes] = list(_messages(4))
    msgs[2] = b"\x00\x01\x00\x00garbage"
    with pytest.raises(LogError, match=r"run\.bag: message 3 on '/joint_states' cannot be read"):
        read_bag(_write(tmp_path, "ros1", msgs), "/joint_states", URDF)


@pytest.mark.parametrize("kind", ["sqlite3", "mcap-file", "ros1"])
def test_missing_topic_lists_the_topics_there_are(tmp_path: Path, kind: str) -> None:
    path = _write(tmp_path, kind, list(_messages(3)))
    there = (
        r"its topics: /joint_states \(sensor_msgs/msg/JointState\), /operator_notes"
        r" \(std_msgs/msg/String\)$"
    )
    with pytest.raises(
        LogError, match=rf"^{path.name}: has no topic '/robot/joint_states'; {there}"
    ):
        read_bag(path, "/robot/joint_states", URDF)
    with pytest.raises(
        LogError, match=r"no topic 'joint_states' \(did you mean '/joint_states'\?\)"
    ):
        read_bag(path, "joint_states", URDF)


@pytest.mark.parametrize("kind", ["mcap", "ros1"])
def test_wrong_message_type(tmp_path: Path, kind: str) -> None:
    path = _write(tmp_path, kind, list(_messages(3)))
    with pytest.raises(
        LogError,
        match=r"topic '/operator_notes' carries std_msgs/msg/String, expected"
        r" sensor_msgs/msg/JointState \(ROS 2\) or sensor_msgs/JointState \(ROS 1\)",
    ):
        read_bag(path, "/operator_notes", URDF)


@pytest.mark.parametrize("count", [0, 1])
def test_fewer_than_two_messages(tmp_path: Path, count: int) -> None:
    path = _write(tmp_path, "mcap", list(_messages(count)))
    with pytest.raises(
        LogError, match=rf"^run: topic '/joint_states' needs at least 2 messages, has {count}$"
    ):
        read_bag(path, "/joint_states", URDF)


def test_not_a_bag(tmp_path: Path) -> None:
    csv = tmp_path / "log.csv"
    csv.write_text("0,1,2\n", encoding="utf-8")
    fake = tmp_path / "fake.bag"
    fake.write_bytes(b"#ROSBAG V1.0\n")
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    folder = tmp_path / "folder"
    folder.mkdir()
    for path, detail in [
        (csv, r"Unrecognized storage format '\.csv'"),
        (fake, r"Bag version"),
        (empty, r"seems to be empty"),
        (folder, r"the folder has no metadata\.yaml"),
    ]:
        with pytest.raises(LogError, match=r"is not a readable ROS bag \(expected a ROS 1") as e:
            read_bag(path, "/joint_states", URDF)
        assert str(e.value).startswith(str(path)) and "\n" not in str(e.value)
        assert re.search(detail, str(e.value)), str(e.value)
    with pytest.raises(LogError, match=r"cannot read .*nowhere\.bag: no such file or folder"):
        read_bag(tmp_path / "nowhere.bag", "/joint_states", URDF)


def test_bad_joint_names(tmp_path: Path) -> None:
    path = _write(tmp_path, "mcap", list(_messages(3)))
    with pytest.raises(ValueError, match="joint_names is empty"):
        read_bag(path, "/joint_states", [])
    with pytest.raises(ValueError, match="joint_names lists 'elbow' twice"):
        read_bag(path, "/joint_states", ["elbow", "wrist", "elbow"])


def test_without_rosbags_the_import_error_names_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "rosbags.highlevel", None)
    with pytest.raises(ModuleNotFoundError) as err:
        read_bag(tmp_path / "run.bag", "/joint_states", URDF)
    assert (err.value.name or "").split(".")[0] == "rosbags"  # the CLI maps it to the extra


def test_a_robot_file_reads_a_bag_as_its_csv(tmp_path: Path) -> None:
    """The UR10e push log written as a ROS 2 mcap bag (joints by name, shuffled, currents as
    effort): the robot file with ``format = "rosbag"`` gives the CSV's residual."""
    from sensorless.offline.robot import load_robot
    from sensorless.offline.signals import signals

    ex = Path(__file__).resolve().parents[2] / "examples" / "ur10e"
    cfg = load_robot(ex / "robot.toml")
    model = cfg.build_model()
    csv_log = ex / "data" / "collision_push_pose_1.csv"
    ref = signals(cfg, model, csv_log)
    data = np.loadtxt(csv_log, delimiter=",")[:400]
    names = list(model.joint_names)
    order = [3, 0, 5, 1, 4, 2]
    ts = get_typestore(Stores.ROS2_HUMBLE)
    bag = tmp_path / "push"
    with Writer2(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/joint_states", JOINT_STATE, typestore=ts)
        for row in data:
            stamp = EPOCH_NS + round((row[0] - data[0, 0]) * 1e9)
            m = {
                "stamp": stamp,
                "names": [names[i] for i in order],
                "position": row[1:7][order],
                "velocity": row[7:13][order],
                "effort": row[13:19][order],
            }
            writer.write(conn, stamp, _serialize(ts, "ros2", m))
    text = (ex / "robot.toml").read_text()
    text = text.replace('urdf = "data/ur10e.urdf"', f'urdf = "{ex}/data/ur10e.urdf"')
    start = text.index("[log]")
    end = text.index("\n[", start + 1)
    text = (
        text[:start]
        + '[log]\nformat = "rosbag"\ntopic = "/joint_states"\neffort = "current"\n'
        + text[end:]
    )
    (tmp_path / "robot.toml").write_text(text)
    bag_cfg = load_robot(tmp_path / "robot.toml")
    got = signals(bag_cfg, bag_cfg.build_model(), bag)
    np.testing.assert_allclose(got.t, ref.t[:400], atol=1e-9)
    np.testing.assert_allclose(got.tau, ref.tau[:400], rtol=0, atol=1e-12)
    np.testing.assert_allclose(got.r, ref.r[:400], atol=1e-6)


def test_another_devices_messages_on_the_topic_are_left_out(tmp_path: Path) -> None:
    arm = _messages()
    gripper = [
        {"stamp": m["stamp"] + 5_000_000, "received": m["received"] + 5_000_000,
         "names": ["gripper"], "position": np.array([0.04]), "velocity": np.array([0.0]),
         "effort": np.array([5.0])}
        for m in arm
    ]  # fmt: skip
    mixed = [m for pair in zip(arm, gripper, strict=True) for m in pair]
    log = read_bag(_write(tmp_path, "mcap", mixed), "/joint_states", URDF)
    t, q, _, effort = _trajectory()
    np.testing.assert_allclose(log.t, t, atol=1e-12)
    np.testing.assert_allclose(log.q, q, atol=1e-12)
    np.testing.assert_allclose(log.effort, effort, atol=1e-12)
