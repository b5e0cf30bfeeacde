"""rcdpr.execution.bag / rcdpr.plots.bag_report: rosbag2 (v9, MCAP) bags via rosbags.

Checked against independent readers: stock rosbags (``AnyReader`` with the definitions embedded
in the bag, and a stock Jazzy type store with our ``.msg`` files registered the stock way — no
rcdpr code on that read path), rosbags' own Reader vs our record scanner on the same file, the
RIHS01 hashes rosidl generated for the installed messages, rosbag2's metadata.yaml v9 field set,
and rclpy's serialize_message bytes (recorded from a real run; rclpy itself in tests/ros/).
"""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from rcdpr.execution import bag as B
from rcdpr.plots import bag_report as BR
from rcdpr.plots.bag_report import write_report
from rcdpr.execution.task_record import cable_accelerations, task_record

from bagutil import stock_read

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


def _make(typename, **values):
    """A rosbags message of the installed definition; ``values`` may name fields it lacks
    (built against an older or newer rcdpr_msgs), every field it has must be given."""
    cls = ts().types[typename]
    return cls(**{k: values[k] for k in cls.__dataclass_fields__
                  if not k.startswith("__") and not k.isupper()})      # constants: defaults


def _plan(n_steps=2, per=3):
    """A small ReconfigurationPlan as a rosbags object (fields of the installed .msg)."""
    T = ts().types
    Time, Point, Pose, PoseStamped, Quat, JointState, Header = _types()
    fields = [f for f in T["rcdpr_msgs/msg/ReconfigurationPlan"].__dataclass_fields__
              if not f.startswith("__")]
    steps = []
    for k in range(n_steps):
        eps = [T["rcdpr_msgs/msg/ExitPoint"](cable=i, position=Point(x=float(k), y=float(i),
                                                                        z=1.0))
               for i in range(8)]
        conf = T["rcdpr_msgs/msg/Configuration"](
            index=k, parameter_names=["w1"], parameter_values=np.array([0.5 * k]),
            exit_points=eps)
        ch = [] if k == 0 else [T["rcdpr_msgs/msg/ExitPointChange"](
            cable=c, from_position=Point(x=k - 1.0, y=0.0, z=1.0),
            to_position=Point(x=float(k), y=0.0, z=1.0)) for c in (0, 2)]
        steps.append(T["rcdpr_msgs/msg/ReconfigurationStep"](
            first_point=k * per, last_point=(k + 1) * per - 1, configuration=conf, changes=ch,
            sequence_margins=np.array([40.0 + k, 30.0 + k][:len(ch)]),
            sequence_min_margin=float("inf") if k == 0 else 30.0 + k,
            sequence_wrench="none" if k == 0 else "task", platform_must_be_supported=False))
    n = n_steps * per
    values = dict(header=_header(1), task_id="t1", map_id="m", robot_id="r", objective="mu1",
                  objective_value=1.0, planner="paper", h1=20, h2=0.25, budget=-1, budget_kind="",
                  steps=steps,
                  path_poses=[Pose(position=Point(x=0.1 * i, y=0.0, z=1.0),
                                   orientation=Quat(x=0.0, y=0.0, z=0.0, w=1.0))
                              for i in range(n)],
                  point_configuration=np.array([i // per for i in range(n)], dtype=np.uint32),
                  n_reconfigurations=n_steps - 1, mu1=float(n_steps - 1), mu2=1.0, mu3_mm=0.0,
                  mu4=2.0, mu5=0.0, mu5_paper=0.0, n_filtered=0, n_dominant=0,
                  n_dominant_classes=0, n_m=0, n_covers=0, n_cover_configs=0,
                  n_covers_per_class=0, n_cover_classes=0, verify_refine=10, verify_worst_margin=25.0,
                  verify_worst_interval=3, verify_worst_fraction=0.5, violations=[],
                  n_supported=0)
    return T["rcdpr_msgs/msg/ReconfigurationPlan"](**{k: values[k] for k in fields})


def _ser(msg):
    return bytes(ts().serialize_cdr(msg, msg.__msgtype__))


#: rclpy's serialize_message (Jazzy, rmw_fastrtps_cpp) of JointState(name=['a'],
#: position=[1.0], effort=[2.0]): 60 bytes of CDR + 8 bytes of uninitialised tail (the empty
#: `velocity` makes rmw_serialize's size estimate 8 bytes too large).
RCLPY_JOINT_STATE = bytes.fromhex(
    "0001000000000000000000000100000000fc1a4801000000020000006100000001000000000000000000f03f"
    "00000000010000000000000000000040fc7e000070931e44")


def _trajectory(t_ns, k, per):
    """A JointTrajectory of step k: one point per path point, positions/velocities/accels."""
    T = ts().types
    Pt = T["trajectory_msgs/msg/JointTrajectoryPoint"]
    Dur = T["builtin_interfaces/msg/Duration"]
    pts = [Pt(positions=np.arange(8.0) + i, velocities=np.full(8, 0.1 * (i - k * per)),
              accelerations=np.full(8, 0.5), effort=np.zeros(0),
              time_from_start=Dur(sec=0, nanosec=10_000_000 * (i - k * per)))
           for i in range(k * per, (k + 1) * per)]
    return T["trajectory_msgs/msg/JointTrajectory"](
        header=_header(t_ns), joint_names=[f"cable_{c}" for c in range(1, 9)], points=pts)


LIMITS = {"rcdpr.cable_speed_limit": "2.36", "rcdpr.cable_accel_limit": "4.0",
          "rcdpr.platform_speed_limit": "0.5", "rcdpr.platform_accel_limit": "1.0",
          "rcdpr.joint_kind": "length"}


def _write_task(path, n_steps=2, per=3, close=True, fail_last=False, custom=None,
                velocity=True, trajectory=True, rclpy_bytes=False, one_at_a_time=False):
    """An executor-like bag: plan, then per step request(s), ack(s), trajectory, poses + joints.

    Joint states are 20 ms apart with velocity 0.1 * (index in the step) m/s (so the finite-
    difference acceleration inside a step is 5 m/s^2); trajectory points carry 0.5 m/s^2.
    ``one_at_a_time``: one request (and ack) per exit-point change, like the sequenced
    executor. ``rclpy_bytes``: also writes :data:`RCLPY_JOINT_STATE` as rclpy produced it.
    """
    Time, Point, Pose, PoseStamped, Quat, JointState, Header = _types()
    plan = _plan(n_steps, per)
    rec = B.BagRecorder(path, custom_data={"rcdpr.task_id": "t1", **(custom or {})})
    t = 1_000_000_000
    written = []

    def w(topic, msg):
        nonlocal t
        t += 10_000_000
        rec.write(topic, t, _ser(msg))
        written.append((topic, t))

    w(B.TOPIC_PLAN, plan)
    for k in range(n_steps):
        step = plan.steps[k]
        # one ExitPointMove per change (one_at_a_time is what every executor bag now holds)
        parts = [[c] for c in step.changes] if step.changes else [[]]
        ok = True
        for i_part, part in enumerate(parts):
            Dur = ts().types["builtin_interfaces/msg/Duration"]
            c = part[0] if part else None
            w(B.TOPIC_REQUEST, _make(
                "rcdpr_msgs/msg/ExitPointMove", header=_header(t), task_id="t1", step=k,
                position=i_part if c is not None else 0xFFFFFFFF, n_moves=len(parts),
                cable=c.cable if c is not None else 255,
                from_position=c.from_position if c is not None else Point(x=0.0, y=0.0, z=0.0),
                to_position=c.to_position if c is not None else Point(x=0.0, y=0.0, z=0.0),
                length_before=2.0, length_payout=2.5, length_after=2.2,
                expected_duration=Dur(sec=1, nanosec=0), platform_supported=False,
                configuration=step.configuration))
            ok = not (fail_last and k == n_steps - 1)
            w(B.TOPIC_ACK, _make("rcdpr_msgs/msg/ReconfigurationAck",
                                 header=_header(t), task_id="t1", step=k, success=ok,
                                 cable=part[0].cable if len(part) == 1 else 255,
                                 message="" if ok else "jam"))
            if not ok:
                break
        if not ok:
            break
        if trajectory:
            w(B.TOPIC_TRAJECTORY, _trajectory(t, k, per))
        if k == 0:                       # a winch driver's report, as the executor records it
            w(B.TOPIC_VIOLATIONS, _make(
                "diagnostic_msgs/msg/DiagnosticStatus", level=2, name="/winch",
                message="t=1.0 s: cable 0 set-point stepped 1.25 m", hardware_id="cable_states",
                values=[_make("diagnostic_msgs/msg/KeyValue", key="stamp_ns", value="1")]))
        for i in range(k * per, (k + 1) * per):
            w(B.TOPIC_POSE, PoseStamped(header=_header(t + 10_000_000),
                                        pose=plan.path_poses[i]))
            w(B.TOPIC_JOINTS, JointState(
                header=_header(t), name=[f"cable_{c}" for c in range(1, 9)],
                position=np.arange(8.0) + i,
                velocity=np.full(8, 0.1 * (i - k * per)) if velocity else np.zeros(0),
                effort=np.full(8, 10.0 + i)))
        if rclpy_bytes:
            t += 10_000_000
            rec.write(B.TOPIC_JOINTS, t, RCLPY_JOINT_STATE)
            written.append((B.TOPIC_JOINTS, t))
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
        (q,) = tm["offered_qos_profiles"]
        rel, dur, depth = B.EXECUTOR_QOS[name.lstrip("/")]
        assert q == {"history": "keep_last", "depth": depth, "reliability": rel,
                     "durability": dur, "deadline": INF, "lifespan": INF,
                     "liveliness": "automatic", "liveliness_lease_duration": INF,
                     "avoid_ros_namespace_conventions": False}
    assert sum(t["message_count"] for t in topics.values()) == meta["message_count"]
    assert meta["ros_distro"] == "jazzy"
    # the copy of the metadata inside the MCAP file (what `ros2 bag info` on the file reads)
    mcap = (tmp_path / "b" / "b.mcap").read_bytes()
    assert b"ros_distro: jazzy" in mcap and b"ros_distro: rosbags" not in mcap


INF = {"sec": 9223372036, "nsec": 854775807}


def test_qos_of_the_publishers_is_recorded(tmp_path):
    # an rclpy QoSProfile, duck-typed: policies are enums with .name, durations .nanoseconds
    from types import SimpleNamespace as NS
    prof = NS(history=NS(name="KEEP_LAST"), depth=7, reliability=NS(name="BEST_EFFORT"),
              durability=NS(name="TRANSIENT_LOCAL"), deadline=NS(nanoseconds=0),
              lifespan=NS(nanoseconds=1_500_000_000), liveliness=NS(name="SYSTEM_DEFAULT"),
              liveliness_lease_duration=NS(nanoseconds=0), avoid_ros_namespace_conventions=False)
    topics = {"/ns/rcdpr/cable_states": "sensor_msgs/msg/JointState", "/x": "std_msgs/msg/Empty"}
    B.BagRecorder(tmp_path / "b", topics, qos={"/x": [prof, B.qos_profile()]}).close()
    meta = yaml.safe_load((tmp_path / "b" / "metadata.yaml").read_text())
    q = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
         for t in meta["rosbag2_bagfile_information"]["topics_with_message_count"]}
    assert q["/x"][0] == {"history": "keep_last", "depth": 7, "reliability": "best_effort",
                          "durability": "transient_local", "deadline": INF,
                          "lifespan": {"sec": 1, "nsec": 500_000_000}, "liveliness": "automatic",
                          "liveliness_lease_duration": INF,
                          "avoid_ros_namespace_conventions": False}
    assert q["/x"][1]["reliability"] == "reliable" and len(q["/x"]) == 2
    # a namespaced executor topic gets the executor's profile
    assert q["/ns/rcdpr/cable_states"][0]["depth"] == 50
    assert B.read_bag(tmp_path / "b").qos["/x"][0].depth == 7       # read back by rosbags
    with pytest.raises(B.BagError, match="QoS policy"):
        B.qos_profile("sometimes")


def test_every_message_decodes_with_stock_rosbags(tmp_path):
    # reproduction: rclpy's bytes are rejected by stock rosbags ...
    from rosbags.serde import SerdeError
    with pytest.raises(SerdeError, match="size mismatch"):
        ts().deserialize_cdr(RCLPY_JOINT_STATE, "sensor_msgs/msg/JointState")
    # ... but a bag written from them is read by stock rosbags, every message, every topic
    _, written = _write_task(tmp_path / "b", n_steps=3, per=4, rclpy_bytes=True,
                             one_at_a_time=True)
    stock = stock_read(tmp_path / "b")
    assert [(topic, t) for topic, _, t, _, _ in stock] == sorted(written, key=lambda w: w[1])
    assert {topic for topic, *_ in stock} == set(B.EXECUTOR_TOPICS)
    mine = B.read_bag(tmp_path / "b").messages
    for (topic, ty, t, msg, _), m in zip(stock, mine):
        assert repr(msg) == repr(m.decode())            # stock decode == ours
        assert bytes(ts().serialize_cdr(msg, ty)) == m.data  # stored bytes are canonical CDR
    rclpy_js = [msg for topic, _, _, msg, _ in stock if topic == B.TOPIC_JOINTS
                and list(msg.name) == ["a"]]
    assert len(rclpy_js) == 3 and list(rclpy_js[0].position) == [1.0]
    assert list(rclpy_js[0].effort) == [2.0] and len(rclpy_js[0].velocity) == 0
    tr = [msg for topic, _, _, msg, _ in stock if topic == B.TOPIC_TRAJECTORY]
    assert len(tr) == 3 and len(tr[1].points) == 4
    np.testing.assert_array_equal(tr[1].points[2].accelerations, np.full(8, 0.5))


def test_write_rejects_bytes_of_another_type_and_writes_nothing(tmp_path):
    rec = B.BagRecorder(tmp_path / "b")
    ack = _ser(_make("rcdpr_msgs/msg/ReconfigurationAck", header=_header(5), task_id="t" * 40,
                     step=1, cable=0, success=True, message=""))
    with pytest.raises(B.BagError, match="PoseStamped"):
        rec.write(B.TOPIC_POSE, 5, ack + bytes(200))
    with pytest.raises(B.BagError, match="encapsulation"):
        rec.write(B.TOPIC_ACK, 5, b"\x07\x07" + ack[2:])
    rec.close()
    assert B.read_bag(tmp_path / "b").messages == []
    with pytest.raises(B.BagError, match="unknown message type"):
        B.BagRecorder(tmp_path / "c", {"/t": "nope_msgs/msg/Nothing"})


def test_flushed_bag_is_readable_after_a_kill_and_marked_incomplete(tmp_path):
    rec, written = _write_task(tmp_path / "b", n_steps=3, close=False, rclpy_bytes=True)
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
    # the recovered bag is a stock bag: every topic and offered QoS kept, stock-readable
    assert rb.topics == B.EXECUTOR_TOPICS and rb.qos == c.qos
    assert c.qos[B.TOPIC_JOINTS] == [B.qos_profile("reliable", "volatile", 50)]
    assert len(stock_read(tmp_path / "killed-recovered")) == len(written)
    rec.close()


def _sequences_json():
    import json
    return json.dumps([{"step": 1, "order": [2, 0], "margins": [812.5, 640.0], "min_margin": 640.0,
                        "wrench": "task", "supported": False},
                       {"step": 2, "order": [0, 2], "margins": [-3.0, 55.0], "min_margin": -3.0,
                        "wrench": "none", "supported": True}])


def test_task_record(tmp_path):
    _write_task(tmp_path / "b", n_steps=3, per=4, fail_last=True, one_at_a_time=True,
                custom={**LIMITS, "rcdpr.sequences": _sequences_json()})
    rec = task_record(B.read_bag(tmp_path / "b"))
    assert rec.task_id == "t1" and rec.step_ranges == [(0, 3, 0), (4, 7, 1), (8, 11, 2)]
    assert [a["success"] for a in rec.acks] == [True, True, True, False]
    # one request per change; each paired with the ack that answered it
    assert [(r["step"], r["cables"], r["success"]) for r in rec.requests] == \
        [(0, [], True), (1, [0], True), (1, [2], True), (2, [0], False)]
    assert all(r["t"] < r["t_ack"] for r in rec.requests)
    assert rec.lengths.shape == rec.tensions.shape == rec.velocities.shape == (8, 8)
    np.testing.assert_array_equal(rec.lengths[:, 0], np.arange(8.0))
    np.testing.assert_array_equal(rec.tensions[:, 0], 10.0 + np.arange(8))
    np.testing.assert_allclose(rec.cable_speed[:, 3], 0.1 * np.r_[0:4, 0:4])
    np.testing.assert_allclose(rec.positions[:, 0], 0.1 * np.arange(8))
    assert rec.limits == {"cable_speed": 2.36, "cable_accel": 4.0, "platform_speed": 0.5,
                          "platform_accel": 1.0, "drum_radius": None, "gearbox_ratio": None}
    assert rec.sequences[1]["supported"] and rec.trajectory["accelerations"].shape == (8, 8)
    t, a, src = cable_accelerations(rec)
    assert src.startswith("rcdpr/cable_trajectory") and np.all(a == 0.5)
    # trajectory point times = header stamp + time_from_start
    assert np.allclose(np.diff(rec.trajectory["t"][:4]), 0.01)


def test_accelerations_by_finite_differences_and_drum_angles(tmp_path):
    _write_task(tmp_path / "b", n_steps=2, per=5, trajectory=False,
                custom={"rcdpr.joint_kind": "drum_angle", "rcdpr.drum_radius": "0.075",
                        "rcdpr.gearbox_ratio": "10.0"})
    rec = task_record(B.read_bag(tmp_path / "b"))
    # motor-side angle theta = rho_R l / r_W (rcdpr.execution.motion): l' = theta' r_W / rho_R
    np.testing.assert_allclose(rec.cable_speed, rec.velocities * 0.0075)
    t, a, src = cable_accelerations(rec)
    assert src.startswith("finite differences")
    # joint states are 20 ms apart, speed grows 0.1 rad/s per state: 5 rad/s^2 x 0.0075 m
    # on the 4 intervals inside each step (interval 4 spans the reconfiguration)
    assert a.shape == (9, 8) and np.allclose(t, 0.5 * (rec.t_joint[1:] + rec.t_joint[:-1]))
    inner = [0, 1, 2, 3, 5, 6, 7, 8]
    np.testing.assert_allclose(a[inner], 0.1 / 0.02 * 0.0075, rtol=1e-9)
    assert a[4, 0] < 0                                    # speed back to 0 in step 2
    # a drum-angle bag without the drum data: no cable speed, said so
    _write_task(tmp_path / "c", custom={"rcdpr.joint_kind": "drum_angle",
                                        "rcdpr.drum_radius": "0.075"})
    rec = task_record(B.read_bag(tmp_path / "c"))
    assert rec.cable_speed is None and cable_accelerations(rec) is None
    assert "without drum radius and gearbox ratio" in rec.notes[0]


def _axes():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots()
    return fig, ax


def _gid(lines, gid):
    return [ln for ln in lines if ln.get_gid() == gid]


def test_report_panels_have_cable_and_limit_lines(tmp_path):
    import matplotlib.pyplot as plt
    _write_task(tmp_path / "b", n_steps=3, per=4, one_at_a_time=True,
                custom={**LIMITS, "rcdpr.sequences": _sequences_json()})
    rec = task_record(B.read_bag(tmp_path / "b"))
    fig, ax = _axes()
    out = BR.plot_cable_speeds(ax, rec)
    assert len(_gid(ax.lines, "cable")) == 8 == len(out["lines"])
    assert sorted(ln.get_ydata()[0] for ln in _gid(ax.lines, "limit")) == [-2.36, 2.36]
    np.testing.assert_allclose(out["lines"][0].get_ydata(), rec.cable_speed[:, 0])
    plt.close(fig)
    fig, ax = _axes()
    out = BR.plot_cable_accels(ax, rec)
    assert len(_gid(ax.lines, "cable")) == 8 and "cable_trajectory" in ax.get_title()
    assert sorted(ln.get_ydata()[0] for ln in _gid(ax.lines, "limit")) == [-4.0, 4.0]
    plt.close(fig)
    fig, ax = _axes()
    out = BR.plot_platform_speed(ax, rec)
    assert len(out["lines"]) == 1 and [ln.get_ydata()[0] for ln in out["limits"]] == [0.5]
    # poses 0.1 m and 20 ms apart inside a step: 5 m/s between consecutive poses
    np.testing.assert_allclose(out["lines"][0].get_ydata()[:3], 0.1 / 0.02)
    # per move: pay-out before its request, travel to the ack, take-up after it
    assert len(_gid(out["spans"], "travel")) == len(rec.requests) == 5
    pays, takes = _gid(out["spans"], "payout"), _gid(out["spans"], "takeup")
    assert len(pays) == len(takes) == 4
    from rcdpr.execution.pulley_move import winch_ramp
    moves = [r for r in rec.requests if r["move"] is not None]
    t_pay = winch_ramp(2.0, 2.5, 2.36, 4.0).duration           # the test bag's lengths, limits
    for span, r in zip(pays, moves):
        x0, x1 = span.get_x(), span.get_x() + span.get_width()          # a Rectangle
        assert x0 == pytest.approx(r["t"] - t_pay) and x1 == pytest.approx(r["t"])
    plt.close(fig)
    fig, ax = _axes()
    out = BR.plot_sequence(ax, rec)
    assert len(out["bars"]) == 4                       # 2 reconfigurations x 2 pulleys
    labels = [t.get_text() for t in out["labels"]]
    assert " 640 N" in labels and " 812 N" in labels and " -3 N" in labels
    assert "step 2: platform must be supported" in labels
    bar_rows = sorted(round(b.patches[0].get_y() + 0.35) for b in out["bars"])
    assert bar_rows == [0, 0, 2, 2]                    # cables 1 and 3 (0-based 0 and 2)
    plt.close(fig)
    for data, title in ((rec.lengths, "len"), (rec.tensions, "ten")):
        fig, ax = _axes()
        assert len(BR.plot_cable_series(ax, rec, data, "u", title)["lines"]) == 8
        plt.close(fig)
    info = write_report(tmp_path / "b", tmp_path / "rep")
    assert info["png"].exists() and info["png"].stat().st_size > 20_000
    assert info["png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list((tmp_path / "rep").glob(".*.png"))                  # no temp file left
    assert info["max_cable_speed"] == pytest.approx(0.3)
    assert info["max_cable_speed_over_limit"] == pytest.approx(0.3 / 2.36)
    assert info["max_cable_accel"] == pytest.approx(0.5)
    # the winch driver's check offline: joint states 20 ms apart, speed steps of 0.1 m/s ->
    # 5 m/s^2 > 4 m/s^2 on every interval inside a step; lengths move 1 m per joint state
    # (the test stream is not kinematic) -> 50 m/s > 2.36 m/s; none across a request
    chk = info["setpoint_check"]
    assert chk.ticks == 12 and chk.nonfinite == 0
    assert chk.speed_violations == chk.accel_violations == 3 * 3   # 3 intervals x 3 steps
    # trajectory points 10 ms and 1 m apart: 100 m/s after the first point of each step
    assert chk.trajectory_points == 12 and chk.trajectory_violations == 3 * 3


def test_report_of_an_old_bag_degrades_gracefully(tmp_path):
    import matplotlib.pyplot as plt
    _write_task(tmp_path / "b", n_steps=3, per=4, fail_last=True, velocity=False,
                trajectory=False)
    rec = task_record(B.read_bag(tmp_path / "b"))
    assert rec.velocities is None and rec.sequences is None and rec.limits["cable_speed"] is None
    fig, ax = _axes()
    out = BR.plot_cable_speeds(ax, rec)
    assert out["lines"] == out["limits"] == [] and "no limit recorded" in ax.get_title()
    assert any("JointState.velocity empty" in t.get_text() for t in ax.texts)
    plt.close(fig)
    fig, ax = _axes()
    assert BR.plot_cable_accels(ax, rec)["lines"] == []
    plt.close(fig)
    fig, ax = _axes()
    out = BR.plot_sequence(ax, rec)
    assert len(out["bars"]) == 3 and out["labels"] == []      # step 2 stopped at its first move
    assert "no sequence margins recorded" in ax.get_title()
    plt.close(fig)
    info = write_report(tmp_path / "b", tmp_path / "rep")
    assert info["png"].exists() and info["max_cable_speed"] is None
    # an unreadable sequence entry is a note, not a failure
    _write_task(tmp_path / "c", custom={"rcdpr.sequences": "{oops"})
    rec = task_record(B.read_bag(tmp_path / "c"))
    assert rec.sequences is None and "unreadable" in rec.notes[0]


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


def test_rclpy_bytes_are_read_and_stored_canonical():
    raw = RCLPY_JOINT_STATE
    m = B.deserialize(raw, "sensor_msgs/msg/JointState")          # bags written before the fix
    assert m.name == ["a"] and list(m.position) == [1.0] and list(m.effort) == [2.0]
    assert len(m.velocity) == 0
    canon = B.canonical_cdr(raw, "sensor_msgs/msg/JointState")
    assert len(canon) == 60 and canon == raw[:4] + bytes(canon[4:])
    # equal to rclpy's bytes except the 8-byte tail and the uninitialised padding inside
    same = [i for i in range(60) if canon[i] == raw[i]]
    assert len(same) >= 60 - 3 - 3                     # two 3-byte alignment gaps (zeroed now)
    assert repr(ts().deserialize_cdr(canon, "sensor_msgs/msg/JointState")) == repr(m)
    # the slack is bounded by the alignment points: header 3 (sec, nanosec, frame_id), name 2,
    # position, velocity, effort 2 each -> 11 -> 3 + 77 bytes
    B.deserialize(raw + bytes(80 - 8), "sensor_msgs/msg/JointState")
    with pytest.raises(B.BagError, match="bytes left"):
        B.deserialize(raw + bytes(81 - 8), "sensor_msgs/msg/JointState")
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
        task_record(B.BagContents(tmp_path, True, [B.BagMessage(B.TOPIC_ACK, "x", 1, b"")]))
    with pytest.raises(B.BagError, match="no messages"):
        task_record(B.BagContents(tmp_path, True, []))


def test_report_reads_sequences_as_the_executor_records_them(tmp_path):
    # rcdpr.sequences = JSON of {"step": k, **ReconfigurationSequence.to_dict()} (executor)
    import json
    import matplotlib.pyplot as plt
    from rcdpr.execution.sequencing import ReconfigurationSequence
    seq = ReconfigurationSequence(order=(2, 0), margins=(12.5, float("-inf")),
                                  min_margin=float("-inf"), wrench="none", supported=True,
                                  lengths_old=np.ones(8), lengths_new=np.ones(8))
    custom = {"rcdpr.sequences": json.dumps([{"step": 1, **seq.to_dict()}], allow_nan=False)}
    _write_task(tmp_path / "b", n_steps=2, per=3, one_at_a_time=True, custom=custom)
    rec = task_record(B.read_bag(tmp_path / "b"))
    fig, ax = _axes()
    out = BR.plot_sequence(ax, rec)
    labels = [t.get_text() for t in out["labels"]]
    assert " 12 N" in labels and "step 1: platform must be supported" in labels
    assert len(out["bars"]) == 2 and len(labels) == 2       # no label for the unknown margin
    plt.close(fig)


#: ReconfigurationAck as an older rcdpr_msgs might have defined it: no ``message``, a uint16
#: cable and an extra ``attempts`` field. A bag recorded with it must decode as recorded.
_OLD_ACK = """std_msgs/Header header
string task_id
uint32 step
uint16 cable
uint8 attempts
bool success
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""


def _old_ack_bag(path):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    old = get_typestore(Stores.ROS2_JAZZY)
    name = "rcdpr_msgs/msg/ReconfigurationAck"
    old.register({name: get_types_from_msg(_OLD_ACK, name)[name]})
    Ack, Header, Time = (old.types[t] for t in (name, "std_msgs/msg/Header",
                                                "builtin_interfaces/msg/Time"))
    msg = Ack(header=Header(stamp=Time(sec=3, nanosec=4), frame_id="base"), task_id="t-old",
              step=2, cable=300, attempts=7, success=True)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection(B.TOPIC_ACK, name, typestore=old)
        w.write(conn, 5, old.serialize_cdr(msg, name))
    return msg


@pytest.mark.parametrize("complete", [True, False])
def test_a_bag_is_decoded_with_the_definitions_it_stores(tmp_path, complete):
    """A bag recorded with another ReconfigurationAck definition decodes as recorded, not
    with the installed one (which has no ``attempts`` and would misread the bytes)."""
    path = tmp_path / "old"
    sent = _old_ack_bag(path)
    if not complete:
        (path / "metadata.yaml").unlink()          # read by the record scanner instead
    contents = B.read_bag(path)
    assert contents.complete is complete
    (m,) = contents.on(B.TOPIC_ACK)
    got = m.decode()
    assert (got.task_id, got.step, got.cable, got.attempts, got.success) == (
        sent.task_id, sent.step, sent.cable, sent.attempts, sent.success)
    assert not hasattr(got, "message")
    with pytest.raises(B.BagError):              # the installed definition cannot read it
        B.deserialize(m.data, m.msgtype)


def test_a_stored_definition_that_does_not_parse_is_a_bag_error():
    with pytest.raises(B.BagError, match="does not parse"):
        B.stored_typestore({"rcdpr_msgs/msg/ReconfigurationAck": "float64[ x\n"})
