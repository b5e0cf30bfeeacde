"""rosbag2 bags of executed tasks, written and read with ``rosbags`` (no ROS needed).

Every task the executor runs is recorded as one rosbag2 directory (format version 9, MCAP
storage, ``ros_distro: jazzy``) holding the plan, every reconfiguration request (exit-point
changes), the cable trajectories, platform pose, cable joint state and acknowledgement, each with
its timestamp and the QoS profile its publisher offers. The ``rcdpr_msgs`` types are registered
in the ``rosbags`` type store from our installed ``.msg`` files, so the embedded definitions and
the RIHS01 type hashes are the ones rosidl generated. Reading decodes with the definitions the
bag itself stores (:func:`stored_typestore`), so a bag outlives a change of the ``.msg`` files.

What is stored: canonical CDR
-----------------------------
The executor hands :meth:`BagRecorder.write` the bytes of rclpy's ``serialize_message``. On
Jazzy with ``rmw_fastrtps_cpp`` those are **not** what DDS puts on the wire: ``rmw_serialize``
sizes the buffer with ``getEstimatedSerializedSize`` and reports that estimate as
``buffer_length`` instead of the length the serializer wrote. The estimate is an upper bound:
it counts alignment padding the serializer does not write (an empty sequence of 8-byte elements
has no element to align, yet the estimate pads for one) and the excess accumulates over nested
fields. A ``JointState`` with an empty ``velocity`` comes out 8 bytes too long, a
``JointTrajectory`` of 30 points 236 bytes; the tail is uninitialised memory (measured:
``b"astrtps_"``). Stock ``rosbags``
rejects more than 3 trailing bytes ("CDR message size mismatch"). :func:`canonical_cdr`
therefore decodes every message on write and stores ``Typestore.serialize_cdr`` of it: the exact
CDR encoding (zeroed padding) that rclpy's ``deserialize_message``, ``ros2 bag play`` and stock
``rosbags`` all read. Bags written before this fix are still read by :func:`deserialize`.

Crash safety
------------
``rosbags`` keeps the current MCAP chunk in memory and writes ``metadata.yaml`` and the MCAP
summary only on ``close()``. :meth:`BagRecorder.flush` closes the pending chunk and flushes
the file, so everything written before a flush survives a kill. A bag whose recorder did not
close (no ``metadata.yaml``, no MCAP footer) is **incomplete**: :func:`read_bag` still reads
it chunk by chunk up to the last complete chunk and reports ``complete=False``;
:func:`recover_bag` rewrites it as a complete bag (like ``ros2 bag reindex``).
"""

from __future__ import annotations

import functools
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Optional

import numpy as np

from rcdpr.errors import RcdprError

#: Topics and types of an executor bag (topic names as the executor publishes them).
TOPIC_PLAN = "/rcdpr/plan"
TOPIC_REQUEST = "/rcdpr/exit_point_changes"
TOPIC_ACK = "/rcdpr/reconfiguration_done"
TOPIC_POSE = "/rcdpr/platform_pose"
TOPIC_JOINTS = "/rcdpr/cable_states"
TOPIC_TRAJECTORY = "/rcdpr/cable_trajectory"
TOPIC_VIOLATIONS = "/rcdpr/setpoint_violations"
EXECUTOR_TOPICS = {
    TOPIC_PLAN: "rcdpr_msgs/msg/ReconfigurationPlan",
    TOPIC_REQUEST: "rcdpr_msgs/msg/ExitPointMove",
    TOPIC_ACK: "rcdpr_msgs/msg/ReconfigurationAck",
    TOPIC_POSE: "geometry_msgs/msg/PoseStamped",
    TOPIC_JOINTS: "sensor_msgs/msg/JointState",
    TOPIC_TRAJECTORY: "trajectory_msgs/msg/JointTrajectory",
    TOPIC_VIOLATIONS: "diagnostic_msgs/msg/DiagnosticStatus",
}
MSGS_PACKAGE = "rcdpr_msgs"
#: ``ros_distro`` written into ``metadata.yaml`` (the type store is ROS 2 Jazzy's).
ROS_DISTRO = "jazzy"
_MCAP_MAGIC = b"\x89MCAP0\r\n"


class BagError(RcdprError):
    """A bag directory that is missing, unreadable or not an rcdpr bag."""


# ----------------------------------------------------------------------------- type store
def msg_directories() -> list[Path]:
    """Where the ``rcdpr_msgs`` ``.msg`` files are looked up, in order.

    ``$RCDPR_MSGS_DIR``; ``<prefix>/share/rcdpr_msgs/msg`` for every prefix of
    ``$AMENT_PREFIX_PATH``; this checkout's ``install/`` tree; its ``rcdpr_msgs/msg`` sources.
    """
    out = []
    if os.environ.get("RCDPR_MSGS_DIR"):
        out.append(Path(os.environ["RCDPR_MSGS_DIR"]))
    for prefix in filter(None, os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)):
        out.append(Path(prefix) / "share" / MSGS_PACKAGE / "msg")
    root = Path(__file__).resolve().parents[3]
    out.append(root / "install" / MSGS_PACKAGE / "share" / MSGS_PACKAGE / "msg")
    out.append(root / MSGS_PACKAGE / "msg")
    return out


@functools.lru_cache(maxsize=1)
def typestore():
    """A ``rosbags`` type store of ROS 2 Jazzy plus every ``rcdpr_msgs`` message.

    Raises
    ------
    BagError
        No directory of :func:`msg_directories` holds the ``.msg`` files.
    """
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    for d in msg_directories():
        files = sorted(d.glob("*.msg")) if d.is_dir() else []
        if files:
            types = {}
            for f in files:
                types.update(get_types_from_msg(f.read_text(), f"{MSGS_PACKAGE}/msg/{f.stem}"))
            ts.register(types)
            return ts
    raise BagError(f"no {MSGS_PACKAGE} .msg files found in any of "
                   f"{[str(d) for d in msg_directories()]}; run `make setup`")


# ------------------------------------------------------------------------------------- QoS
#: rmw's RMW_DURATION_INFINITE as rosbag2 writes it ({sec, nsec}); what Fast DDS reports for
#: a publisher created with the default (unset) deadline, lifespan and liveliness lease.
INFINITE = (9223372036, 854775807)


def qos_profile(reliability: str = "reliable", durability: str = "volatile", depth: int = 10,
                history: str = "keep_last"):
    """A ``rosbags`` ``Qos`` as a publisher with these policies offers it.

    Deadline, lifespan and liveliness lease are infinite and liveliness ``automatic``: what
    ``get_publishers_info_by_topic`` reports under Fast DDS for a publisher that leaves them
    at their defaults (measured on Jazzy; rosbag2 records those discovered values). History
    and depth are the publisher's own (discovery reports ``unknown`` / 0 for them).
    """
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                    QosReliability, QosTime)

    inf = QosTime(*INFINITE)
    try:
        return Qos(QosHistory[history.upper()], int(depth), QosReliability[reliability.upper()],
                   QosDurability[durability.upper()], inf, inf, QosLiveliness.AUTOMATIC, inf,
                   False)
    except KeyError as exc:
        raise BagError(f"unknown QoS policy value {exc}") from None


def qos_from_profile(profile):
    """The ``rosbags`` ``Qos`` of an rclpy ``QoSProfile`` (duck-typed: no ROS import here).

    Unset durations (0 ns) become infinite and ``system_default`` liveliness ``automatic``,
    which is what Fast DDS resolves them to and rosbag2 records.
    """
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                    QosReliability, QosTime)

    def dur(d):
        ns = int(getattr(d, "nanoseconds", 0))
        return QosTime(*INFINITE) if ns <= 0 or ns >= 9223372036854775807 else \
            QosTime(ns // 1_000_000_000, ns % 1_000_000_000)

    def name(policy):
        return getattr(policy, "name", str(policy)).upper()

    live = name(profile.liveliness)
    return Qos(QosHistory[name(profile.history)], int(profile.depth),
               QosReliability[name(profile.reliability)], QosDurability[name(profile.durability)],
               dur(profile.deadline), dur(profile.lifespan),
               QosLiveliness.AUTOMATIC if live == "SYSTEM_DEFAULT" else QosLiveliness[live],
               dur(profile.liveliness_lease_duration),
               bool(profile.avoid_ros_namespace_conventions))


#: QoS the executor's publishers offer (docs/executor.md), by topic name without namespace;
#: the recorder uses it for a topic it is given no profile for.
EXECUTOR_QOS = {
    TOPIC_PLAN.lstrip("/"): ("reliable", "transient_local", 1),
    TOPIC_REQUEST.lstrip("/"): ("reliable", "transient_local", 1),
    TOPIC_ACK.lstrip("/"): ("reliable", "volatile", 20),
    TOPIC_POSE.lstrip("/"): ("reliable", "volatile", 50),
    TOPIC_JOINTS.lstrip("/"): ("reliable", "volatile", 50),
    TOPIC_TRAJECTORY.lstrip("/"): ("reliable", "transient_local", 1),
    TOPIC_VIOLATIONS.lstrip("/"): ("reliable", "volatile", 200),
}


def default_qos(topic: str) -> list:
    """``[Qos]`` of :data:`EXECUTOR_QOS` for ``topic`` (any namespace prefix), else ``[]``."""
    rel = topic.lstrip("/")
    for name, (rel_, dur, depth) in EXECUTOR_QOS.items():
        if rel == name or rel.endswith("/" + name):
            return [qos_profile(rel_, dur, depth)]
    return []


# ------------------------------------------------------------------------------------- CDR
def _alignment_points(obj) -> int:
    """Number of places CDR may align at in a decoded ``rosbags`` message (an upper bound).

    Every scalar and string, every sequence length and every primitive array's elements,
    recursively. Each can add at most 7 padding bytes, in the real encoding or in rmw's size
    estimate.
    """
    if isinstance(obj, np.ndarray):
        return 2
    if isinstance(obj, (list, tuple)):
        return 1 + sum(_alignment_points(o) for o in obj)
    fields = getattr(obj, "__dataclass_fields__", None)
    if not fields:
        return 1
    # rosbags lists a message's constants (upper-case names) as fields too; they are not encoded
    return sum(_alignment_points(getattr(obj, f)) for f in fields
               if not f.startswith("__") and not f.isupper())


def stored_typestore(definitions: Mapping[str, str]):
    """A ``rosbags`` type store built only from the message definitions a bag stores.

    ``definitions`` maps a message type to the ``ros2msg`` text its MCAP schema holds (the
    type's ``.msg`` followed by every dependency, as rosbag2 and ``rosbags`` write it). Types
    whose definition is empty are left out; :class:`BagMessage` decodes those with the
    installed :func:`typestore`. A bag recorded before a ``.msg`` changed is thus decoded with
    the definitions it was recorded with, as stock ``rosbags``' ``AnyReader`` does.

    Raises
    ------
    BagError
        A stored definition does not parse.
    """
    key = tuple(sorted((t, d) for t, d in definitions.items() if d))
    return _stored_typestore(key) if key else None


@functools.lru_cache(maxsize=8)
def _stored_typestore(key: tuple):
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.EMPTY)
    types: dict = {}
    for msgtype, text in key:
        try:
            types.update(get_types_from_msg(text, msgtype))
        except Exception as exc:  # noqa: BLE001 - rosbags raises TypesysError / parse errors
            raise BagError(f"{msgtype}: the definition stored in the bag does not parse: "
                           f"{exc}") from exc
    try:
        ts.register(types)
    except Exception as exc:  # noqa: BLE001 - conflicting definitions inside one bag
        raise BagError(f"the bag stores conflicting message definitions: {exc}") from exc
    return ts


def _decode(data, msgtype: str, ts=None):
    """``(message, trailing bytes)`` of CDR ``data``; :class:`BagError` if it does not decode.

    ``ts`` is the type store to decode with (default: the installed :func:`typestore`).

    Trailing bytes beyond CDR's final padding (3) are accepted up to 7 per alignment point of
    the decoded message (:func:`_alignment_points`): rmw_fastrtps' size estimate exceeds the
    real size by at most the padding it counts there (module docstring). More means the
    bytes are not a ``msgtype``.
    """
    if len(data) < 4 or bytes(data[:2]) not in (b"\x00\x00", b"\x00\x01"):
        raise BagError(f"{msgtype}: invalid or unsupported CDR encapsulation")
    if ts is None:
        ts = typestore()
    try:
        md = ts.get_msgdef(msgtype)
    except Exception as exc:  # noqa: BLE001 - rosbags raises TypesysError
        raise BagError(f"{msgtype}: unknown message type ({exc})") from exc
    func = md.deserialize_cdr_le if data[1] else md.deserialize_cdr_be
    try:
        msg, pos = func(memoryview(data)[4:], 0, md.cls, ts)
    except Exception as exc:  # noqa: BLE001 - rosbags raises struct/Serde/Value errors
        raise BagError(f"{msgtype}: cannot decode a recorded message: {exc}") from exc
    left = len(data) - 4 - pos
    if left > 3 + 7 * _alignment_points(msg):
        raise BagError(f"{msgtype}: {left} bytes left after the message "
                       f"(wrong type definition?)")
    return msg, left


def deserialize(data: bytes, msgtype: str):
    """Decode CDR bytes of ``msgtype``: canonical ones, and rclpy's over-long ones.

    Same decoder as ``rosbags``' ``Typestore.deserialize_cdr``; also accepts the trailing
    bytes of rclpy's ``serialize_message`` (bags written before :func:`canonical_cdr`).

    Raises
    ------
    BagError
        Bad encapsulation header, undecodable bytes, or more bytes left than that slack.
    """
    return _decode(data, msgtype)[0]


def canonical_cdr(data, msgtype: str) -> bytes:
    """The exact CDR encoding of a serialized message, as stock readers expect it.

    ``data`` may carry rclpy's trailing bytes (module docstring); the result is
    ``Typestore.serialize_cdr`` of the decoded message (same endianness, zeroed padding):
    decoding it with stock ``rosbags`` or rclpy gives the same message.

    Raises
    ------
    BagError
        ``data`` is not a ``msgtype``.
    """
    msg, _ = _decode(data, msgtype)
    return bytes(typestore().serialize_cdr(msg, msgtype, little_endian=bool(data[1])))


# ----------------------------------------------------------------------------------- writing
class BagRecorder:
    """Write one rosbag2 bag (version 9, MCAP) of serialized CDR messages.

    Parameters
    ----------
    path : path-like
        Bag directory to create (must not exist; its parent is created).
    topics : mapping of str to str
        Topic name -> message type (``pkg/msg/Name``) of every connection.
    custom_data : mapping of str to str, optional
        Stored in ``metadata.yaml`` ``custom_data`` (rosbag2 v9), e.g. the task id.
    qos : mapping of str to profile(s), optional
        Topic name -> the QoS its publisher offers: an rclpy ``QoSProfile``, a ``rosbags``
        ``Qos``, or a list of them (one per publisher). Topics not given get
        :func:`default_qos` (the executor's profiles by topic name).
    """

    def __init__(self, path, topics: Mapping[str, str] = EXECUTOR_TOPICS,
                 custom_data: Optional[Mapping[str, str]] = None,
                 qos: Optional[Mapping[str, object]] = None):
        from rosbags.interfaces import Qos
        from rosbags.rosbag2 import StoragePlugin, Writer

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        ts = typestore()
        for t, ty in topics.items():
            try:
                ts.get_msgdef(ty)
            except Exception as exc:  # noqa: BLE001 - rosbags raises TypesysError
                raise BagError(f"topic {t!r}: unknown message type {ty!r} ({exc})") from None

        def profiles(topic):
            given = (qos or {}).get(topic)
            if given is None:
                return default_qos(topic)
            items = given if isinstance(given, (list, tuple)) and not isinstance(given, Qos) \
                else [given]
            return [q if isinstance(q, Qos) else qos_from_profile(q) for q in items]

        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        for k, v in {"rcdpr.outcome": "incomplete", **dict(custom_data or {})}.items():
            self._writer.set_custom_data(str(k), str(v))
        self._writer.open()
        self._types = dict(topics)
        self._conn = {t: self._writer.add_connection(t, ty, typestore=ts,
                                                     offered_qos_profiles=profiles(t))
                      for t, ty in topics.items()}
        self.counts = {t: 0 for t in topics}
        self.closed = False
        self.flush()                     # schemas and channels are on disk from the start

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        """Append one serialized message with its timestamp [ns since the epoch].

        ``data`` (e.g. rclpy's ``serialize_message``) is stored as :func:`canonical_cdr`.

        Raises
        ------
        BagError
            Undeclared topic, or ``data`` is not a message of the topic's type (nothing is
            written).
        """
        if topic not in self._conn:
            raise BagError(f"topic {topic!r} was not declared for bag {self.path}")
        raw = canonical_cdr(data, self._types[topic])
        self._writer.write(self._conn[topic], int(timestamp_ns), raw)
        self.counts[topic] += 1

    def flush(self) -> None:
        """Close the pending MCAP chunk and flush it to the file (survives a kill)."""
        storage = self._writer.storage
        # rosbags has no public flush: close_chunk() is what its own writer calls on size/close.
        if storage is not None and storage.chunk.bio.tell():
            storage.close_chunk()
        if storage is not None:
            storage.bio.flush()

    def close(self, outcome: str = "completed") -> Path:
        """Write the MCAP summary and ``metadata.yaml``; ``outcome`` goes into custom_data.

        ``rosbags`` writes ``ros_distro: rosbags``; the copy of the metadata inside the MCAP
        file and ``metadata.yaml`` get :data:`ROS_DISTRO` instead (our type store's distro).
        """
        if not self.closed:
            self._writer.set_custom_data("rcdpr.outcome", str(outcome))
            storage = self._writer.storage
            close_storage = storage.close
            storage.close = lambda version, metadata: close_storage(version,
                                                                    _with_distro(metadata))
            self._writer.close()
            meta = self.path / "metadata.yaml"
            tmp = meta.with_suffix(".yaml.tmp")
            tmp.write_text(_with_distro(meta.read_text()), "utf8")
            tmp.replace(meta)
            self.closed = True
        return self.path


def _with_distro(text: str) -> str:
    """rosbag2 metadata YAML ``text`` with ``ros_distro`` set to :data:`ROS_DISTRO`."""
    import yaml

    info = yaml.safe_load(text)
    inner = info.get("rosbag2_bagfile_information", info)
    inner["ros_distro"] = ROS_DISTRO
    return yaml.safe_dump(info, default_flow_style=False, sort_keys=False)


# ----------------------------------------------------------------------------------- reading
@dataclass
class BagMessage:
    """One recorded message: topic, type, timestamp [ns] and its CDR bytes."""

    topic: str
    msgtype: str
    timestamp: int
    data: bytes
    #: Type store of the definitions the bag stores (:func:`stored_typestore`); ``None``: the
    #: installed :func:`typestore`.
    types: object = field(default=None, repr=False, compare=False)

    def decode(self):
        """The message as a ``rosbags`` dataclass (fields named as in the ``.msg``).

        Decoded with the definition stored in the bag when it has one for this type (a bag
        recorded before a ``.msg`` changed still decodes as recorded), else with the installed
        one. Accepts the trailing bytes of bags written before :func:`canonical_cdr`.
        """
        ts = self.types
        if ts is not None and self.msgtype not in ts.fielddefs:
            ts = None
        return _decode(self.data, self.msgtype, ts)[0]


@dataclass
class BagContents:
    """What :func:`read_bag` returns.

    Attributes
    ----------
    path : Path
    complete : bool
        False when the recorder did not close the bag (killed): no ``metadata.yaml``/footer.
    messages : list of BagMessage
        In file order (the order they were written).
    custom_data : dict
        ``metadata.yaml`` custom data (empty for an incomplete bag).
    qos : dict
        Topic -> list of ``rosbags`` ``Qos`` its publishers offered, as recorded.
    topics : dict
        Topic -> message type of every connection (also those without messages).
    """

    path: Path
    complete: bool
    messages: list = field(default_factory=list)
    custom_data: dict = field(default_factory=dict)
    qos: dict = field(default_factory=dict)
    topics: dict = field(default_factory=dict)

    def on(self, topic: str) -> list:
        """Messages of one topic, in order (``topic`` may omit a namespace prefix)."""
        rel = topic.lstrip("/")
        return [m for m in self.messages
                if m.topic == topic or m.topic.endswith("/" + rel)]


def _mcap_file(path: Path) -> Path:
    files = sorted(path.glob("*.mcap"))
    if not files:
        raise BagError(f"{path}: no .mcap file in the bag directory")
    return files[0]


def _u(fmt: str, buf, off: int):
    return struct.unpack_from(fmt, buf, off)


def _string(buf, off: int) -> tuple[str, int]:
    (n,) = _u("<I", buf, off)
    return bytes(buf[off + 4: off + 4 + n]).decode(), off + 4 + n


def _channel_qos(body, off: int) -> list:
    """Offered QoS of a channel record whose metadata map starts at ``off``."""
    from rosbags.rosbag2.metadata import parse_qos

    (n,) = _u("<I", body, off)
    off, end = off + 4, off + 4 + n
    while off < end:
        key, off = _string(body, off)
        value, off = _string(body, off)
        if key == "offered_qos_profiles":
            return parse_qos(value)
    return []


def _scan_records(buf, channels: dict, schemas: dict, out: list,
                  definitions: Optional[dict] = None) -> None:
    """Parse MCAP records of ``buf`` (top level or a chunk's records) until it runs out.

    ``channels`` maps a channel id to ``(topic, message type, offered QoS)``;
    ``definitions``, if given, receives ``message type -> stored ros2msg definition``.
    """
    off, end = 0, len(buf)
    while off + 9 <= end:
        op = buf[off]
        (n,) = _u("<Q", buf, off + 1)
        body_start, body_end = off + 9, off + 9 + n
        if body_end > end:
            return                                   # truncated record: stop (killed writer)
        body = memoryview(buf)[body_start:body_end]
        if op == 0x03:                               # schema: id, name, encoding, data
            (sid,) = _u("<H", body, 0)
            name, pos = _string(body, 2)
            encoding, pos = _string(body, pos)
            text, _ = _string(body, pos)
            schemas[sid] = name
            if definitions is not None and encoding == "ros2msg":
                definitions[name] = text
        elif op == 0x04:                             # channel
            cid, sid = _u("<HH", body, 0)
            topic, pos = _string(body, 4)
            _encoding, pos = _string(body, pos)
            channels[cid] = (topic, schemas.get(sid, ""), _channel_qos(body, pos))
        elif op == 0x05:                             # message
            (cid,) = _u("<H", body, 0)
            (log_time,) = _u("<Q", body, 6)
            topic, msgtype, _ = channels.get(cid, ("", "", []))
            out.append(BagMessage(topic, msgtype, int(log_time), bytes(body[22:])))
        elif op == 0x06:                             # chunk (uncompressed: rosbags default)
            pos = 28
            compression, pos = _string(body, pos)
            (size,) = _u("<Q", body, pos)
            if compression:
                raise BagError(f"compressed MCAP chunks ({compression}) are not supported "
                               f"for incomplete bags")
            _scan_records(bytes(body[pos + 8: pos + 8 + size]), channels, schemas, out,
                          definitions)
        off = body_end


def scan_mcap(file, channels: Optional[dict] = None,
              definitions: Optional[dict] = None) -> list:
    """Messages of an MCAP file read record by record, tolerating a truncated end.

    Used for bags whose writer was killed (no summary, no footer); stops at the first
    incomplete record. Only uncompressed chunks (what :class:`BagRecorder` writes).
    ``channels``, if given, receives ``id -> (topic, type, offered QoS)``; ``definitions``
    ``message type -> stored ros2msg definition``.
    """
    data = Path(file).read_bytes()
    if not data.startswith(_MCAP_MAGIC):
        raise BagError(f"{file}: not an MCAP file")
    out: list = []
    body = data[len(_MCAP_MAGIC):]
    if body.endswith(_MCAP_MAGIC):
        body = body[: -len(_MCAP_MAGIC)]
    _scan_records(body, {} if channels is None else channels, {}, out, definitions)
    return out


def read_bag(path) -> BagContents:
    """Read every message of a bag directory, complete or incomplete.

    A complete bag (``metadata.yaml`` present) is read with ``rosbags``' ``Reader``; an
    incomplete one with :func:`scan_mcap`. Messages come in file order.
    """
    path = Path(path)
    if not path.is_dir():
        raise BagError(f"{path}: not a bag directory")
    if not (path / "metadata.yaml").exists():
        channels: dict = {}
        definitions: dict = {}
        msgs = scan_mcap(_mcap_file(path), channels, definitions)
        ts = stored_typestore(definitions)
        for m in msgs:
            m.types = ts
        return BagContents(path, False, msgs, {}, {t: q for t, _, q in channels.values()},
                           {t: ty for t, ty, _ in channels.values()})
    from rosbags.rosbag2 import Reader

    out = []
    qos: dict = {}
    with Reader(path) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        for conn in reader.connections:
            qos[conn.topic] = list(conn.ext.offered_qos_profiles)
        ts = stored_typestore({c.msgtype: c.msgdef.data for c in reader.connections
                               if c.msgdef.format.name == "MSG"})
        for conn, t, raw in reader.messages():
            out.append(BagMessage(conn.topic, conn.msgtype, int(t), bytes(raw), ts))
    import yaml

    info = yaml.safe_load((path / "metadata.yaml").read_text()) or {}
    custom = dict((info.get("rosbag2_bagfile_information") or {}).get("custom_data") or {})
    # Reader yields in timestamp order; equal stamps keep file order, which is what we want.
    return BagContents(path, True, out, custom, qos, topics)


def recover_bag(path, dst=None) -> Path:
    """Rewrite an incomplete bag as a complete one (``metadata.yaml`` + MCAP summary).

    Parameters
    ----------
    path : path-like
        The incomplete bag directory.
    dst : path-like, optional
        Where to write the recovered bag; default ``<path>-recovered``.
    """
    path = Path(path)
    contents = read_bag(path)
    dst = Path(dst) if dst is not None else path.with_name(Path(path).name + "-recovered")
    topics = dict(contents.topics)
    for m in contents.messages:
        topics.setdefault(m.topic, m.msgtype)
    rec = BagRecorder(dst, topics, custom_data=contents.custom_data,
                      qos={t: q for t, q in contents.qos.items() if q})
    for m in contents.messages:
        rec.write(m.topic, m.timestamp, m.data)
    rec.close(contents.custom_data.get("rcdpr.outcome", "incomplete") if contents.complete
              else "incomplete")
    return dst
