"""rosbag2 bags of executed tasks, written and read with ``rosbags`` (no ROS needed).

Every task the executor runs is recorded as one rosbag2 directory (format version 9, MCAP
storage) holding the plan, every reconfiguration request (exit-point changes), platform pose,
cable joint state and acknowledgement, each with its timestamp. Messages are stored as the CDR
bytes rclpy's ``serialize_message`` produces; the ``rcdpr_msgs`` types are registered in the
``rosbags`` type store from our installed ``.msg`` files, so the embedded definitions and the
RIHS01 type hashes are the ones rosidl generated and a stock ``ros2 bag info`` / ``ros2 bag
play`` accepts the bag.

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
EXECUTOR_TOPICS = {
    TOPIC_PLAN: "rcdpr_msgs/msg/ReconfigurationPlan",
    TOPIC_REQUEST: "rcdpr_msgs/msg/ReconfigurationPlan",
    TOPIC_ACK: "rcdpr_msgs/msg/ReconfigurationAck",
    TOPIC_POSE: "geometry_msgs/msg/PoseStamped",
    TOPIC_JOINTS: "sensor_msgs/msg/JointState",
}
MSGS_PACKAGE = "rcdpr_msgs"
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


#: Trailing bytes accepted after a decoded message. Fast DDS (rclpy's ``serialize_message``,
#: and so what DDS and ``ros2 bag record`` store) pads the payload of some messages, e.g. a
#: ``JointState`` with an empty ``velocity`` or a ``Configuration`` without exit points, with
#: up to 8 bytes after the last field; ``rosbags``' ``deserialize_cdr`` accepts only 3.
MAX_TRAILING_PADDING = 8


def deserialize(data: bytes, msgtype: str):
    """Decode CDR bytes of ``msgtype`` as rclpy/Fast DDS serialized them.

    Same decoder as ``rosbags``' ``Typestore.deserialize_cdr``, accepting up to
    :data:`MAX_TRAILING_PADDING` trailing padding bytes.

    Raises
    ------
    BagError
        Bad encapsulation header, undecodable bytes, or more bytes left than padding.
    """
    if len(data) < 4 or bytes(data[:2]) not in (b"\x00\x00", b"\x00\x01"):
        raise BagError(f"{msgtype}: invalid or unsupported CDR encapsulation")
    ts = typestore()
    md = ts.get_msgdef(msgtype)
    func = md.deserialize_cdr_le if data[1] else md.deserialize_cdr_be
    try:
        msg, pos = func(data[4:], 0, md.cls, ts)
    except Exception as exc:  # noqa: BLE001 - rosbags raises struct/Serde/Value errors
        raise BagError(f"{msgtype}: cannot decode a recorded message: {exc}") from exc
    if len(data) - 4 - pos > MAX_TRAILING_PADDING:
        raise BagError(f"{msgtype}: {len(data) - 4 - pos} bytes left after the message "
                       f"(wrong type definition?)")
    return msg


# ----------------------------------------------------------------------------------- writing
class BagRecorder:
    """Write one rosbag2 bag (version 9, MCAP) of pre-serialized CDR messages.

    Parameters
    ----------
    path : path-like
        Bag directory to create (must not exist; its parent is created).
    topics : mapping of str to str
        Topic name -> message type (``pkg/msg/Name``) of every connection.
    custom_data : mapping of str to str, optional
        Stored in ``metadata.yaml`` ``custom_data`` (rosbag2 v9), e.g. the task id.
    """

    def __init__(self, path, topics: Mapping[str, str] = EXECUTOR_TOPICS,
                 custom_data: Optional[Mapping[str, str]] = None):
        from rosbags.rosbag2 import StoragePlugin, Writer

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        ts = typestore()
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        for k, v in {"rcdpr.outcome": "incomplete", **dict(custom_data or {})}.items():
            self._writer.set_custom_data(str(k), str(v))
        self._writer.open()
        self._conn = {t: self._writer.add_connection(t, ty, typestore=ts)
                      for t, ty in topics.items()}
        self.counts = {t: 0 for t in topics}
        self.closed = False
        self.flush()                     # schemas and channels are on disk from the start

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        """Append one serialized message with its timestamp [ns since the epoch]."""
        if topic not in self._conn:
            raise BagError(f"topic {topic!r} was not declared for bag {self.path}")
        self._writer.write(self._conn[topic], int(timestamp_ns), bytes(data))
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
        """Write the MCAP summary and ``metadata.yaml``; ``outcome`` goes into custom_data."""
        if not self.closed:
            self._writer.set_custom_data("rcdpr.outcome", str(outcome))
            self._writer.close()
            self.closed = True
        return self.path


# ----------------------------------------------------------------------------------- reading
@dataclass
class BagMessage:
    """One recorded message: topic, type, timestamp [ns] and its CDR bytes."""

    topic: str
    msgtype: str
    timestamp: int
    data: bytes

    def decode(self):
        """The message as a ``rosbags`` dataclass (fields named as in the ``.msg``).

        Uses :func:`deserialize`, which tolerates Fast DDS's trailing padding.
        """
        return deserialize(self.data, self.msgtype)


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
    """

    path: Path
    complete: bool
    messages: list = field(default_factory=list)
    custom_data: dict = field(default_factory=dict)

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


def _scan_records(buf, channels: dict, schemas: dict, out: list) -> None:
    """Parse MCAP records of ``buf`` (top level or a chunk's records) until it runs out."""
    off, end = 0, len(buf)
    while off + 9 <= end:
        op = buf[off]
        (n,) = _u("<Q", buf, off + 1)
        body_start, body_end = off + 9, off + 9 + n
        if body_end > end:
            return                                   # truncated record: stop (killed writer)
        body = memoryview(buf)[body_start:body_end]
        if op == 0x03:                               # schema
            (sid,) = _u("<H", body, 0)
            name, _ = _string(body, 2)
            schemas[sid] = name
        elif op == 0x04:                             # channel
            cid, sid = _u("<HH", body, 0)
            topic, _ = _string(body, 4)
            channels[cid] = (topic, schemas.get(sid, ""))
        elif op == 0x05:                             # message
            (cid,) = _u("<H", body, 0)
            (log_time,) = _u("<Q", body, 6)
            topic, msgtype = channels.get(cid, ("", ""))
            out.append(BagMessage(topic, msgtype, int(log_time), bytes(body[22:])))
        elif op == 0x06:                             # chunk (uncompressed: rosbags default)
            pos = 28
            compression, pos = _string(body, pos)
            (size,) = _u("<Q", body, pos)
            if compression:
                raise BagError(f"compressed MCAP chunks ({compression}) are not supported "
                               f"for incomplete bags")
            _scan_records(bytes(body[pos + 8: pos + 8 + size]), channels, schemas, out)
        off = body_end


def scan_mcap(file) -> list:
    """Messages of an MCAP file read record by record, tolerating a truncated end.

    Used for bags whose writer was killed (no summary, no footer); stops at the first
    incomplete record. Only uncompressed chunks (what :class:`BagRecorder` writes).
    """
    data = Path(file).read_bytes()
    if not data.startswith(_MCAP_MAGIC):
        raise BagError(f"{file}: not an MCAP file")
    out: list = []
    body = data[len(_MCAP_MAGIC):]
    if body.endswith(_MCAP_MAGIC):
        body = body[: -len(_MCAP_MAGIC)]
    _scan_records(body, {}, {}, out)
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
        return BagContents(path, False, scan_mcap(_mcap_file(path)), {})
    from rosbags.rosbag2 import Reader

    out = []
    with Reader(path) as reader:
        for conn, t, raw in reader.messages():
            out.append(BagMessage(conn.topic, conn.msgtype, int(t), bytes(raw)))
        pass
    import yaml

    info = yaml.safe_load((path / "metadata.yaml").read_text()) or {}
    custom = dict((info.get("rosbag2_bagfile_information") or {}).get("custom_data") or {})
    # Reader yields in timestamp order; equal stamps keep file order, which is what we want.
    return BagContents(path, True, out, custom)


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
    topics = {}
    for m in contents.messages:
        topics.setdefault(m.topic, m.msgtype)
    rec = BagRecorder(dst, topics, custom_data=contents.custom_data)
    for m in contents.messages:
        rec.write(m.topic, m.timestamp, m.data)
    rec.close(contents.custom_data.get("rcdpr.outcome", "incomplete") if contents.complete
              else "incomplete")
    return dst


# ------------------------------------------------------------------------------ report data
@dataclass
class TaskRecord:
    """An executor bag laid out for plotting (see :func:`task_record`).

    Arrays share the order of the recorded messages; times are seconds since the first
    message. ``path_index`` is the 0-based path point of each pose (the executor streams each
    path point once, in order).
    """

    complete: bool
    outcome: str
    task_id: str
    plan: object
    step_ranges: list
    t_pose: np.ndarray
    positions: np.ndarray
    path_index: np.ndarray
    t_joint: np.ndarray
    lengths: np.ndarray
    tensions: np.ndarray
    cable_names: list
    requests: list
    acks: list
    t0_ns: int


def task_record(contents: BagContents) -> TaskRecord:
    """Decode an executor bag: plan, poses, joint states, requests and acknowledgements."""
    msgs = contents.messages
    if not msgs:
        raise BagError(f"{contents.path}: the bag holds no messages")
    t0 = min(m.timestamp for m in msgs)
    plans = [m.decode() for m in contents.on(TOPIC_PLAN)]
    if not plans:
        raise BagError(f"{contents.path}: no plan on {TOPIC_PLAN}; not an executor bag")
    plan = plans[0]
    poses = contents.on(TOPIC_POSE)
    joints = contents.on(TOPIC_JOINTS)
    pos = np.array([[p.position.x, p.position.y, p.position.z]
                    for p in (m.decode().pose for m in poses)]).reshape(-1, 3)
    dj = [m.decode() for m in joints]
    m_c = len(dj[0].name) if dj else 0
    requests = []
    for m in contents.on(TOPIC_REQUEST):
        r = m.decode()
        requests.append({"t": (m.timestamp - t0) * 1e-9, "step": len(r.steps) - 1,
                         "n_changes": len(r.steps[-1].changes) if r.steps else 0})
    acks = []
    for m in contents.on(TOPIC_ACK):
        a = m.decode()
        acks.append({"t": (m.timestamp - t0) * 1e-9, "step": int(a.step),
                     "success": bool(a.success), "message": a.message})
    return TaskRecord(
        complete=contents.complete,
        outcome=contents.custom_data.get("rcdpr.outcome", "incomplete"),
        task_id=plan.task_id, plan=plan,
        step_ranges=[(int(s.first_point), int(s.last_point), int(s.configuration.index))
                     for s in plan.steps],
        t_pose=np.array([(m.timestamp - t0) * 1e-9 for m in poses]),
        positions=pos, path_index=np.arange(len(poses)),
        t_joint=np.array([(m.timestamp - t0) * 1e-9 for m in joints]),
        lengths=np.array([d.position for d in dj], dtype=float).reshape(-1, m_c),
        tensions=np.array([d.effort for d in dj], dtype=float).reshape(-1, m_c),
        cable_names=list(dj[0].name) if dj else [],
        requests=requests, acks=acks, t0_ns=t0)
