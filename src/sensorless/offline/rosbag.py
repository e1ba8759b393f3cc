"""Recorded joint logs from ROS bags: ``sensor_msgs/JointState`` messages on one topic.

Reads a ROS 1 ``.bag`` file, a ROS 2 bag folder (``metadata.yaml`` beside sqlite3 ``.db3`` or
``.mcap`` files) or a single ROS 2 ``.mcap`` (or ``.db3``) file, through the optional
dependency `rosbags <https://pypi.org/project/rosbags/>`_ (``pip install 'sensorless[ros]'``).
A bag that embeds no message definitions (ROS 2 Humble and older sqlite3 bags) is read with
rosbags' ROS 1 Noetic or ROS 2 Humble type store; ``JointState`` is the same in every distro.

What a message must hold: a header stamp, and for every joint the caller names (the URDF's
unlocked joints, matched by name, in any order; other joints such as a gripper's are
ignored) a position, an effort and — in every message or in none — a velocity, all finite.

Messages that carry none of the model's joints (another device publishing on the same
topic, e.g. a gripper's own JointState) are left out first; message numbers count the rest.
Nothing else is dropped silently: a missing joint, a missing or mis-sized array, a value that is
not finite, a time stamp that does not increase, velocities in some messages but not in
others raise :class:`~sensorless.offline.logfile.LogError` naming the file, the message
(1-based index among the topic's messages, in the bag's order; this is the "row" of a bag:
``JointLog.first_row`` is 1 and sample k is message k + 1), its stamp and the joint.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from sensorless.config import COMPRESSED
from sensorless.core.model import FloatArray
from sensorless.offline.jointlog import JointLog, LogError

if TYPE_CHECKING:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys.store import Typestore

JOINT_STATE = "sensor_msgs/msg/JointState"
"""The type's name as rosbags spells it for both ROS versions."""
JOINT_STATE_NAMES = (JOINT_STATE, "sensor_msgs/JointState")
EXPECTED_TYPE = "sensor_msgs/msg/JointState (ROS 2) or sensor_msgs/JointState (ROS 1)"
NS = 1_000_000_000


def _stamp(ns: int) -> str:
    """A time in integer nanoseconds as exact seconds: ``1700000000.010000000 s``."""
    sign = "-" if ns < 0 else ""
    sec, nsec = divmod(abs(ns), NS)
    return f"{sign}{sec}.{nsec:09d} s"


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def read_bag(
    path: str | Path,
    topic: str,
    joint_names: Sequence[str],
    effort_is_current: bool = False,
) -> JointLog:
    """Read the ``sensor_msgs/JointState`` messages on ``topic`` of a ROS bag.

    ``joint_names`` (n,) are the joints to return, in the order of the returned columns (the
    URDF's unlocked joints in model order); each message is matched to them by name.

    Returns a :class:`~sensorless.offline.logfile.JointLog` of N = the number of messages:

    - ``t`` (N,) [s] from the first message: the messages' header stamps
      (``sec + nanosec·1e-9``, differenced in integer nanoseconds so that no precision is
      lost to the epoch); only if every header stamp is zero (a publisher that never sets
      them), the bag's receive (record) times instead. A zero stamp among set ones is an
      error, not a fallback.
    - ``q`` (N, n) [rad] from ``position``.
    - ``qd`` (N, n) [rad/s] from ``velocity`` when every message has one
      (``qd_measured=True``); when no message has one, the backward difference of ``q`` over
      the actual time steps, the first sample copying the second (``qd_measured=False``), as
      for CSV logs.
    - ``effort`` (N, n) from ``effort``, required: joint torque [N·m], or motor current [A]
      when ``effort_is_current`` (the field's meaning is the driver's; ROS means torque).
    - ``first_row=1``: for a bag a "row" is the 1-based message index on the topic.

    Raises :class:`~sensorless.offline.logfile.LogError` (one line, naming the file) when the
    path does not exist or is not a bag, the topic is absent (the message lists the topics
    there are, with their types) or carries another type, there are fewer than 2 messages,
    or a message breaks a rule of the module docstring (naming the message, its stamp and
    the joint). Raises ``ModuleNotFoundError`` (``name == "rosbags"``) when rosbags is not
    installed, and ``ValueError`` for an empty or repeated ``joint_names``.
    """
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    names = list(joint_names)
    if not names:
        raise ValueError("read_bag: joint_names is empty; name at least one joint")
    if len(set(names)) != len(names):
        twice = next(j for j in names if names.count(j) > 1)
        raise ValueError(f"read_bag: joint_names lists {twice!r} twice")
    if not path.exists():
        raise LogError(f"cannot read {path}: no such file or folder")
    not_a_bag = (
        f"{path}: is not a readable ROS bag (expected a ROS 1 .bag file, a ROS 2 bag folder with"
        " metadata.yaml, or a .mcap or .db3 file)"
    )
    if path.is_dir() and not (path / "metadata.yaml").is_file():
        raise LogError(f"{not_a_bag}: the folder has no metadata.yaml")
    if path.is_file():
        with path.open("rb") as f:
            head = f.read(8)
        kind = next((k for magic, k in COMPRESSED.items() if head.startswith(magic)), None)
        if kind is not None:
            raise LogError(f"{not_a_bag}: it is {kind}-compressed: decompress it first")
    is_ros1 = path.suffix == ".bag"  # how AnyReader tells the versions apart
    default_store = get_typestore(Stores.ROS1_NOETIC if is_ros1 else Stores.ROS2_HUMBLE)
    name = path.name or str(path)

    try:
        reader = AnyReader([path], default_typestore=default_store)
        reader.open()
    except (AnyReaderError, FileNotFoundError, UnicodeDecodeError) as exc:
        raise LogError(f"{not_a_bag}: {_one_line(exc)}") from None
    try:
        messages = _messages(reader, name, topic, default_store, is_ros1)
    finally:
        reader.close()
    # several publishers on one topic (a gripper's own JointState): a message with none of
    # the model's joints is another device's, not a gap; one with some but not all is an error
    ours = set(names)
    messages = [(r, m) for r, m in messages if ours & set(m.name)]
    if len(messages) < 2:
        raise LogError(f"{name}: topic {topic!r} needs at least 2 messages, has {len(messages)}")
    return _to_log(path, name, topic, names, messages, effort_is_current)


def _messages(
    reader: AnyReader, name: str, topic: str, default_store: Typestore, is_ros1: bool
) -> list[tuple[int, Any]]:
    """(receive time [ns], decoded message) of every message on ``topic``, in bag order."""
    from rosbags.highlevel import AnyReaderError
    from rosbags.rosbag1 import ReaderError as Reader1Error
    from rosbags.rosbag2 import ReaderError as Reader2Error
    from rosbags.serde import SerdeError

    topics = reader.topics
    if topic not in topics:
        there = (
            ", ".join(f"{k} ({v.msgtype or 'several types'})" for k, v in topics.items()) or "none"
        )
        hint = next(
            (f" (did you mean {k!r}?)" for k in topics if k.strip("/") == topic.strip("/")), ""
        )
        raise LogError(f"{name}: has no topic {topic!r}{hint}; its topics: {there}")
    connections = [c for c in reader.connections if c.topic == topic]
    for c in connections:
        if c.msgtype not in JOINT_STATE_NAMES:
            raise LogError(f"{name}: topic {topic!r} carries {c.msgtype}, expected {EXPECTED_TYPE}")
    # a bag whose other topics embed definitions but this one does not: the stock type
    store = reader.typestore if JOINT_STATE in reader.typestore.fielddefs else default_store
    deserialize = store.deserialize_ros1 if is_ros1 else store.deserialize_cdr
    messages: list[tuple[int, Any]] = []
    try:
        for _, received, raw in reader.messages(connections):
            messages.append((received, deserialize(raw, JOINT_STATE)))
    except (SerdeError, AnyReaderError, Reader1Error, Reader2Error) as exc:
        raise LogError(
            f"{name}: message {len(messages) + 1} on {topic!r} cannot be read: {_one_line(exc)}"
        ) from None
    return messages


def _first_bad(data: FloatArray) -> list[tuple[int, int]]:
    """(message, joint) of the first non-finite value in ``data`` (N, n), if any."""
    bad = np.argwhere(~np.isfinite(data))
    return [(int(bad[0][0]), int(bad[0][1]))] if bad.size else []


def _to_log(
    path: Path,
    name: str,
    topic: str,
    names: list[str],
    messages: list[tuple[int, Any]],
    effort_is_current: bool,
) -> JointLog:
    """Match every message's joints to ``names`` and check it (see the module docstring)."""
    count, n = len(messages), len(names)
    stamps = [m.header.stamp.sec * NS + m.header.stamp.nanosec for _, m in messages]
    from_header = any(stamps)
    if from_header and not all(stamps):
        k = stamps.index(0)
        set_at = next(i for i, s in enumerate(stamps) if s)
        raise LogError(
            f"{name}: message {k + 1} on {topic!r} has a zero header stamp while message"
            f" {set_at + 1} has {_stamp(stamps[set_at])}; stamp every message or none"
        )
    ns = stamps if from_header else [received for received, _ in messages]
    which = "header stamp" if from_header else "receive time (all header stamps are zero)"
    label = "stamp" if from_header else "received"

    q = np.empty((count, n))
    qd = np.empty((count, n))
    effort = np.empty((count, n))
    has_velocity = np.zeros(count, dtype=bool)
    columns: dict[tuple[str, ...], list[int]] = {}  # a message's joint names → where ours are
    for k, (_, msg) in enumerate(messages):
        where = f"{name}: message {k + 1} ({label} {_stamp(ns[k])})"
        listed = tuple(msg.name)
        idx = columns.get(listed)
        if idx is None:
            position = {j: i for i, j in enumerate(listed)}
            missing = [j for j in names if j not in position]
            if missing:
                raise LogError(
                    f"{where}: joint {missing[0]!r} is missing (the message has"
                    f" {', '.join(map(repr, listed)) or 'no joints'})"
                )
            twice = next((j for j in names if listed.count(j) > 1), None)
            if twice is not None:
                raise LogError(f"{where}: joint {twice!r} is listed twice")
            idx = columns[listed] = [position[j] for j in names]
        size = len(listed)
        for field, array in (("position", msg.position), ("effort", msg.effort)):
            if len(array) != size:
                what = len(array) or "no"
                raise LogError(f"{where}: {what} {field} values for {size} joint names")
        q[k] = msg.position[idx]
        effort[k] = msg.effort[idx]
        if len(msg.velocity):
            if len(msg.velocity) != size:
                raise LogError(
                    f"{where}: {len(msg.velocity)} velocity values for {size} joint names"
                )
            qd[k] = msg.velocity[idx]
            has_velocity[k] = True

    qd_measured = bool(has_velocity[0])
    if not np.all(has_velocity == qd_measured):
        k = int(np.argmax(has_velocity != qd_measured))
        state = "has no velocity while message 1 has" if qd_measured else "has velocities"
        tail = "" if qd_measured else " while message 1 has none"
        raise LogError(
            f"{name}: message {k + 1} ({label} {_stamp(ns[k])}) {state}{tail}; give velocities"
            " in every message or in none"
        )
    fields = {"position": q, "velocity": qd, "effort": effort}
    if not qd_measured:
        del fields["velocity"]
    bad = [(k, j, f) for f, data in fields.items() for k, j in _first_bad(data)]
    if bad:
        k, j, field = min(bad)  # the earliest message
        raise LogError(
            f"{name}: message {k + 1} ({label} {_stamp(ns[k])}), joint {names[j]!r}:"
            f" {field} is {fields[field][k, j]} (not finite)"
        )

    relative = np.array([s - ns[0] for s in ns], dtype=np.int64)
    steps_ns = np.diff(relative)
    if np.any(steps_ns <= 0):
        k = int(np.argmax(steps_ns <= 0)) + 1
        raise LogError(
            f"{name}: message {k + 1}: {which} {_stamp(ns[k])} does not increase (message"
            f" {k}: {_stamp(ns[k - 1])})"
        )
    t: FloatArray = relative.astype(np.float64) / NS  # exact ns, one rounding
    if not qd_measured:  # backward difference over the actual steps; first copies the second
        qd[1:] = np.diff(q, axis=0) / np.diff(t)[:, None]
        qd[0] = qd[1]
    return JointLog(
        path=path,
        t=t,
        q=q,
        qd=qd,
        effort=effort,
        effort_is_current=effort_is_current,
        qd_measured=qd_measured,
        first_row=1,
    )
