"""rcdpr.execution.bag / rcdpr.plots.bag_report: rosbag2 (v9, MCAP) bags written and read with rosbags.

Checked against independent readers: rosbags' own Reader vs our record scanner on the same
file, the RIHS01 hashes rosidl generated for the installed messages, rosbag2's metadata.yaml
v9 field set, and (when rclpy is importable) rclpy's serialize_message bytes.
"""

import dataclasses
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from rcdpr.execution import bag as B
from rcdpr.plots.bag_report import write_report

ROOT = Path(__file__).resolve().parent.parent
INSTALLED = ROOT / "install" / "rcdpr_msgs" / "share" / "rcdpr_msgs" / "msg"


def ts():
    return B.typestore()


def _types():
    from rosbags.typesys.stores.ros2_jazzy import (builtin_interfaces__msg__Time as Time,
                                                   geometry_msgs__msg__Point as Point,
                                                   geometry_msgs__msg__Pose as Pose,
                                                   geometry_msgs__msg__PoseStamped as PoseStamped,
                                                   geometry_msgs__msg__Quaternion as Quat,
                                                   sensor_msgs__msg__JointState as JointState,
                                                   std_msgs__msg__Header as Header)
    return Time, Point, Pose, PoseStamped, Quat, JointState, Header


def _header(t_ns, frame="base"):
    Time, *_, Header = _types()
    return Header(stamp=Time(sec=t_ns // 10**9, nanosec=t_ns % 10**9), frame_id=frame)


def _plan(n_steps=2, per=3):
    """A small ReconfigurationPlan as a rosbags object (fields of the installed .msg)."""
    T = ts().types
    Time, Point, Pose, PoseStamped, Quat, JointState, Header = _types()
    fields = [f for f in T["rcdpr_msgs/msg/ReconfigurationPlan"].__dataclass_fields__
              if not f.startswith("__")]
    steps = []
    for k in range(n_steps):
        eps = [T["rcdpr_msgs/msg/ExitPoint"](cable=i + 1, position=Point(x=float(k), y=float(i),
                                                                            z=1.0))
               for i in range(8)]
        conf = T["rcdpr_msgs/msg/Configuration"](
            index=k, parameter_names=["w1"], parameter_values=np.array([0.5 * k]),
            exit_points=eps)
        ch = [] if k == 0 else [T["rcdpr_msgs/msg/ExitPointChange"](
            cable=1, from_position=Point(x=k - 1.0, y=0.0, z=1.0),
            to_position=Point(x=float(k), y=0.0, z=1.0))]
        steps.append(T["rcdpr_msgs/msg/ReconfigurationStep"](
            first_point=k * per, last_point=(k + 1) * per - 1, configuration=conf, changes=ch))
    n = n_steps * per
    values = dict(header=_header(1), task_id="t1", map_id="m", objective="mu1",
                  objective_value=1.0, planner="paper", h1=20, h2=0.25, budget=-1, steps=steps,
                  path_poses=[Pose(position=Point(x=0.1 * i, y=0.0, z=1.0),
                                   orientation=Quat(x=0.0, y=0.0, z=0.0, w=1.0))
                              for i in range(n)],
                  point_configuration=np.array([i // per for i in range(n)], dtype=np.uint32),
                  n_reconfigurations=n_steps - 1, mu1=float(n_steps - 1), mu2=1.0, mu3=0.0,
                  mu4=2.0, mu5=0.0)
    return T["rcdpr_msgs/msg/ReconfigurationPlan"](**{k: values[k] for k in fields})


def _ser(msg):
    return ts().serialize_cdr(msg, msg.__msgtype__)


def _write_task(path, n_steps=2, per=3, close=True, fail_last=False):
    """An executor-like bag: plan, then per step request, ack, poses + joint states."""
    T = ts().types
    Time, Point, Pose, PoseStamped, Quat, JointState, Header = _types()
    plan = _plan(n_steps, per)
    rec = B.BagRecorder(path, custom_data={"rcdpr.task_id": "t1"})
    t = 1_000_000_000
    written = []

    def w(topic, msg):
        nonlocal t
        t += 10_000_000
        rec.write(topic, t, _ser(msg))
        written.append((topic, t))

    w(B.TOPIC_PLAN, plan)
    for k in range(n_steps):
        req = dataclasses.replace(plan, steps=plan.steps[:k + 1])
        w(B.TOPIC_REQUEST, req)
        ok = not (fail_last and k == n_steps - 1)
        w(B.TOPIC_ACK, T["rcdpr_msgs/msg/ReconfigurationAck"](
            header=_header(t), task_id="t1", step=k, success=ok, message="" if ok else "jam"))
        if not ok:
            break
        for i in range(k * per, (k + 1) * per):
            w(B.TOPIC_POSE, PoseStamped(header=_header(t + 10_000_000),
                                        pose=plan.path_poses[i]))
            w(B.TOPIC_JOINTS, JointState(header=_header(t), name=[f"cable_{c}" for c in
                                                                   range(1, 9)],
                                         position=np.arange(8.0) + i,
                                         velocity=np.zeros(0), effort=np.full(8, 10.0 + i)))
        rec.flush()
    if close:
        rec.close("succeeded")
    return rec, written


def test_registered_types_have_the_hashes_rosidl_generated():
    if not INSTALLED.is_dir():
        pytest.skip("rcdpr_msgs not built (make setup)")
    files = sorted(INSTALLED.glob("*.json"))
    assert files
    for f in files:
        want = json.loads(f.read_text())["type_hashes"][0]["hash_string"]
        assert ts().hash_rihs01(f"rcdpr_msgs/msg/{f.stem}") == want, f.stem


def test_round_trip_in_order_with_timestamps_and_both_readers_agree(tmp_path):
    _, written = _write_task(tmp_path / "b")
    c = B.read_bag(tmp_path / "b")
    assert c.complete and c.custom_data == {"rcdpr.task_id": "t1", "rcdpr.outcome": "succeeded"}
    by_topic = {}
    for topic, t in written:
        by_topic.setdefault(topic, []).append(t)
    for topic, stamps in by_topic.items():
        assert [m.timestamp for m in c.on(topic)] == stamps
    scanned = B.scan_mcap(next((tmp_path / "b").glob("*.mcap")))
    assert [(m.topic, m.timestamp, m.data) for m in scanned] == \
        [(m.topic, m.timestamp, m.data) for m in sorted(c.messages, key=lambda m: m.timestamp)]
    assert [(m.topic, m.timestamp) for m in scanned] == written   # file order = write order


def test_metadata_has_the_rosbag2_v9_fields(tmp_path):
    _write_task(tmp_path / "b")
    info = yaml.safe_load((tmp_path / "b" / "metadata.yaml").read_text())
    meta = info["rosbag2_bagfile_information"]
    assert set(meta) == {"version", "storage_identifier", "duration", "starting_time",
                         "message_count", "topics_with_message_count", "compression_format",
                         "compression_mode", "relative_file_paths", "files", "custom_data",
                         "ros_distro"}
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert meta["relative_file_paths"] == ["b.mcap"] and (tmp_path / "b" / "b.mcap").exists()
    assert set(meta["duration"]) == {"nanoseconds"}
    assert set(meta["starting_time"]) == {"nanoseconds_since_epoch"}
    assert meta["files"][0]["path"] == "b.mcap"
    assert meta["files"][0]["message_count"] == meta["message_count"]
    assert isinstance(meta["custom_data"], dict)      # a null map would trip yaml-cpp
    topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert set(topics) == set(B.EXECUTOR_TOPICS)
    for name, t in topics.items():
        tm = t["topic_metadata"]
        assert set(tm) == {"name", "type", "serialization_format", "offered_qos_profiles",
                           "type_description_hash"}
        assert tm["type"] == B.EXECUTOR_TOPICS[name] and tm["serialization_format"] == "cdr"
        assert tm["type_description_hash"] == ts().hash_rihs01(tm["type"])
        assert isinstance(tm["offered_qos_profiles"], list)        # v9: a YAML sequence
    assert sum(t["message_count"] for t in topics.values()) == meta["message_count"]


def test_flushed_bag_is_readable_after_a_kill_and_marked_incomplete(tmp_path):
    rec, written = _write_task(tmp_path / "b", n_steps=3, close=False)
    # simulate the kill: copy the directory as it is on disk now (flushed, never closed) ...
    shutil.copytree(tmp_path / "b", tmp_path / "killed")
    # ... and a kill in the middle of writing a chunk: cut the file inside the last chunk
    mcap = next((tmp_path / "killed").glob("*.mcap"))
    shutil.copytree(tmp_path / "killed", tmp_path / "cut")
    cut = next((tmp_path / "cut").glob("*.mcap"))
    data = mcap.read_bytes()
    cut.write_bytes(data[: int(0.7 * len(data))])
    c = B.read_bag(tmp_path / "killed")
    assert not c.complete and c.custom_data == {}
    assert [(m.topic, m.timestamp) for m in c.messages] == written
    c2 = B.read_bag(tmp_path / "cut")
    assert not c2.complete and 0 < len(c2.messages) < len(written)
    assert [(m.topic, m.timestamp) for m in c2.messages] == written[: len(c2.messages)]
    # recovery writes a complete bag holding the same messages
    rb = B.read_bag(B.recover_bag(tmp_path / "killed"))
    assert rb.complete and rb.custom_data["rcdpr.outcome"] == "incomplete"
    assert [(m.topic, m.timestamp, m.data) for m in rb.messages] == \
        [(m.topic, m.timestamp, m.data) for m in c.messages]
    rec.close()


def test_task_record_and_report_png(tmp_path):
    _write_task(tmp_path / "b", n_steps=3, per=4, fail_last=True)
    rec = B.task_record(B.read_bag(tmp_path / "b"))
    assert rec.task_id == "t1" and rec.step_ranges == [(0, 3, 0), (4, 7, 1), (8, 11, 2)]
    assert [a["success"] for a in rec.acks] == [True, True, False]
    assert [r["n_changes"] for r in rec.requests] == [0, 1, 1]
    assert rec.lengths.shape == rec.tensions.shape == (8, 8)
    np.testing.assert_array_equal(rec.lengths[:, 0], np.arange(8.0))
    np.testing.assert_array_equal(rec.tensions[:, 0], 10.0 + np.arange(8))
    np.testing.assert_allclose(rec.positions[:, 0], 0.1 * np.arange(8))
    info = write_report(tmp_path / "b", tmp_path / "rep")
    assert info["png"].exists() and info["png"].stat().st_size > 20_000
    assert info["png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list((tmp_path / "rep").glob(".*.png"))                  # no temp file left


def test_report_cli(tmp_path):
    _write_task(tmp_path / "b")
    env_py = [sys.executable, "-m", "rcdpr", "report"]
    r = subprocess.run(env_py + [str(tmp_path / "b"), "--out", str(tmp_path)],
                       capture_output=True, text=True, cwd=ROOT,
                       env={"PYTHONPATH": str(ROOT / "src"), "PATH": "/usr/bin:/bin"})
    assert r.returncode == 0, r.stderr
    assert "b-report.png" in r.stdout and (tmp_path / "b-report.png").exists()
    r = subprocess.run(env_py + [str(tmp_path / "nope")], capture_output=True, text=True,
                       cwd=ROOT, env={"PYTHONPATH": str(ROOT / "src"), "PATH": "/usr/bin:/bin"})
    assert r.returncode == 2 and "rcdpr report: error: BAG:" in r.stderr
    assert "Traceback" not in r.stderr


def test_fast_dds_trailing_padding_is_accepted():
    # bytes of rclpy's serialize_message (Fast DDS 2.14) for
    # JointState(name=['a'], position=[1.0], effort=[2.0]): 8 padding bytes after `effort`
    raw = bytes.fromhex("0001000000000000000000000100000000fc1a480100000002000000610000000100"
                        "0000000000000000f03f00000000010000000000000000000040fc7e000070931e44")
    from rosbags.serde import SerdeError
    with pytest.raises(SerdeError):
        ts().deserialize_cdr(raw, "sensor_msgs/msg/JointState")          # stock: rejected
    m = B.deserialize(raw, "sensor_msgs/msg/JointState")
    assert m.name == ["a"] and list(m.position) == [1.0] and list(m.effort) == [2.0]
    assert len(m.velocity) == 0
    with pytest.raises(B.BagError, match="bytes left"):
        B.deserialize(raw + bytes(8), "sensor_msgs/msg/JointState")
    with pytest.raises(B.BagError, match="encapsulation"):
        B.deserialize(b"\x07\x07" + raw[2:], "sensor_msgs/msg/JointState")


def test_rclpy_bytes_decode_when_ros_is_available():
    ser = pytest.importorskip("rclpy.serialization")
    msgs = pytest.importorskip("rcdpr_msgs.msg")
    if not hasattr(msgs, "Configuration"):          # the source folder, not the built package
        pytest.skip("rcdpr_msgs not on the path (run through scripts/rcdpr-env)")
    from sensor_msgs.msg import JointState
    cases = [(JointState(), "sensor_msgs/msg/JointState"),
             (JointState(name=["a", "b"], position=[1.0, 2.0], effort=[3.0, 4.0]),
              "sensor_msgs/msg/JointState"),
             (msgs.Configuration(index=3), "rcdpr_msgs/msg/Configuration"),
             (msgs.ReconfigurationAck(task_id="x", step=4, success=False, message="m"),
              "rcdpr_msgs/msg/ReconfigurationAck")]
    for msg, name in cases:
        out = B.deserialize(ser.serialize_message(msg), name)
        if name.endswith("JointState"):
            assert list(out.name) == list(msg.name) and list(out.effort) == list(msg.effort)
        elif name.endswith("Ack"):
            assert (out.task_id, out.step, out.success, out.message) == ("x", 4, False, "m")
        else:
            assert out.index == 3 and out.exit_points == []


def test_bad_bags(tmp_path):
    with pytest.raises(B.BagError, match="not a bag directory"):
        B.read_bag(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(B.BagError, match="no .mcap file"):
        B.read_bag(tmp_path / "empty")
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "junk.mcap").write_bytes(b"not an mcap")
    with pytest.raises(B.BagError, match="not an MCAP file"):
        B.read_bag(tmp_path / "junk")
    rec = B.BagRecorder(tmp_path / "b", {B.TOPIC_ACK: "rcdpr_msgs/msg/ReconfigurationAck"})
    with pytest.raises(B.BagError, match="was not declared"):
        rec.write("/other", 1, b"\x00\x01\x00\x00")
    rec.close()
    with pytest.raises(B.BagError, match="no plan"):
        B.task_record(B.BagContents(tmp_path, True, [B.BagMessage(B.TOPIC_ACK, "x", 1, b"")]))
    with pytest.raises(B.BagError, match="no messages"):
        B.task_record(B.BagContents(tmp_path, True, []))
