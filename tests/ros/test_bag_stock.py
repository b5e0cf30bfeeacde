"""Our bags read by stock tools: rosbags' AnyReader and rclpy's deserialize_message.

Messages are serialized by rclpy exactly as the executor does (``serialize_message``, whose
bytes under rmw_fastrtps_cpp are longer than the CDR they hold when a message has empty
sequences) and written with ``rcdpr.bag.BagRecorder``; the read path is stock only
(tests/bagutil.py ``stock_read``). The recorded QoS is compared with what DDS discovery reports
for the very publishers, and a bag of the real executor is read the same way.
"""

import json
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from bagutil import stock_read
from rcdpr.execution import bag as B

PEERS = Path(__file__).parent / "peers"
CASE = "tubular-inner"

pytestmark = pytest.mark.ros


def _rclpy_types():
    from diagnostic_msgs.msg import DiagnosticStatus
    from geometry_msgs.msg import PoseStamped
    from rcdpr_msgs.msg import ExitPointMove, ReconfigurationAck, ReconfigurationPlan
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory
    return {"rcdpr_msgs/msg/ReconfigurationPlan": ReconfigurationPlan,
            "rcdpr_msgs/msg/ExitPointMove": ExitPointMove,
            "diagnostic_msgs/msg/DiagnosticStatus": DiagnosticStatus,
            "rcdpr_msgs/msg/ReconfigurationAck": ReconfigurationAck,
            "geometry_msgs/msg/PoseStamped": PoseStamped,
            "sensor_msgs/msg/JointState": JointState,
            "trajectory_msgs/msg/JointTrajectory": JointTrajectory}


def _messages():
    """(topic, rclpy message) of every kind the executor records, empty sequences included."""
    sys.path.insert(0, str(PEERS))
    from exec_plans import make_plan
    from builtin_interfaces.msg import Duration
    from geometry_msgs.msg import PoseStamped
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
    from rcdpr_msgs.msg import ExitPointMove, ReconfigurationAck
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    plan = make_plan("stock", 3, 4)
    request = ExitPointMove(task_id="stock", step=1, position=0, n_moves=4, cable=3,
                            length_before=2.0, length_payout=2.6, length_after=2.5,
                            platform_supported=True, configuration=plan.steps[1].configuration)
    names = [f"cable_{i}" for i in range(1, 9)]
    out = [(B.TOPIC_PLAN, plan), (B.TOPIC_REQUEST, request),
           (B.TOPIC_REQUEST, ExitPointMove(position=ExitPointMove.NO_CHANGE)),
           (B.TOPIC_VIOLATIONS, DiagnosticStatus(level=DiagnosticStatus.ERROR, name="/w",
                                                 message="jump",
                                                 values=[KeyValue(key="a", value="1")])),
           (B.TOPIC_ACK, ReconfigurationAck(task_id="stock", step=1, success=True)),
           (B.TOPIC_ACK, ReconfigurationAck(task_id="stock", step=2, success=False,
                                            message="pulley 3 jammed"))]
    for i in range(6):
        ps = PoseStamped()
        ps.header.frame_id = "base"
        ps.header.stamp.nanosec = 1000 * i
        ps.pose = plan.path_poses[i]
        out.append((B.TOPIC_POSE, ps))
        vel = [] if i % 2 else [0.01 * i] * 8                       # empty velocity: over-long
        out.append((B.TOPIC_JOINTS, JointState(header=ps.header, name=names,
                                               position=[1.0 + i + c for c in range(8)],
                                               velocity=vel, effort=[100.0 + i] * 8)))
    out.append((B.TOPIC_JOINTS, JointState()))                    # every sequence empty
    out.append((B.TOPIC_JOINTS, JointState(name=["a"], position=[float("nan")])))
    pts = [JointTrajectoryPoint(positions=[0.1 * k] * 8, velocities=[0.2] * 8,
                                accelerations=[] if k == 0 else [0.3] * 8,
                                time_from_start=Duration(sec=k, nanosec=5_000_000))
           for k in range(30)]                       # 30 points: rclpy adds 236 bytes
    out.append((B.TOPIC_TRAJECTORY, JointTrajectory(joint_names=names, points=pts)))
    out.append((B.TOPIC_TRAJECTORY, JointTrajectory()))
    return out


def test_rclpy_serialized_messages_read_by_stock_rosbags_and_rclpy(tmp_path):
    from rclpy.serialization import deserialize_message, serialize_message

    msgs = _messages()
    raw = [serialize_message(m) for _, m in msgs]
    # the root cause, measured: rclpy's bytes carry a tail stock rosbags rejects
    ts = B.typestore()
    over = 0
    for (topic, m), r in zip(msgs, raw):
        try:
            ts.deserialize_cdr(r, B.EXECUTOR_TOPICS[topic])
        except Exception as exc:  # noqa: BLE001 - rosbags' SerdeError
            assert "size mismatch" in str(exc) or "Invalid string length" in str(exc), exc
            over += 1
    assert over >= 4, "expected rclpy's over-long bytes for messages with empty sequences"

    rec = B.BagRecorder(tmp_path / "b")
    for k, ((topic, _), r) in enumerate(zip(msgs, raw)):
        rec.write(topic, 1_000_000_000 + k, r)
    rec.close("succeeded")

    stock = stock_read(tmp_path / "b")
    assert [(t, ts_) for t, _, ts_, _, _ in stock] == \
        [(topic, 1_000_000_000 + k) for k, (topic, _) in enumerate(msgs)]
    assert {t for t, *_ in stock} == set(B.EXECUTOR_TOPICS)
    types = _rclpy_types()
    for (topic, original), (_, msgtype, _, _, data) in zip(msgs, stock):
        back = deserialize_message(data, types[msgtype])
        if topic == B.TOPIC_JOINTS and any(np.isnan(original.position)):
            assert np.isnan(back.position[0]) and list(back.name) == ["a"]
        else:
            assert back == original, topic                  # rclpy decodes every message
        assert len(data) <= len(serialize_message(back))    # the CDR without rclpy's tail


def test_recorded_qos_is_what_dds_reports_for_the_publishers(tmp_path, ros_domain_id):
    import rclpy
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(ros_domain_id))
    node = rclpy.create_node("m3_bag_qos_probe", context=ctx)
    try:
        types = _rclpy_types()
        profiles = {
            B.TOPIC_PLAN: QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                     durability=DurabilityPolicy.TRANSIENT_LOCAL),
            B.TOPIC_JOINTS: QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE),
            B.TOPIC_POSE: QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)}
        topics = {t: B.EXECUTOR_TOPICS[t] for t in profiles}
        pubs = {t: node.create_publisher(types[topics[t]], t, q) for t, q in profiles.items()}
        B.BagRecorder(tmp_path / "b", topics,
                      qos={t: p.qos_profile for t, p in pubs.items()}).close()
        meta = yaml.safe_load((tmp_path / "b" / "metadata.yaml").read_text())
        recorded = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
                    for t in meta["rosbag2_bagfile_information"]["topics_with_message_count"]}
        for topic, pub in pubs.items():
            (info,) = node.get_publishers_info_by_topic(topic)
            found, (q,) = info.qos_profile, recorded[topic]
            assert q["reliability"] == found.reliability.name.lower()
            assert q["durability"] == found.durability.name.lower()
            assert q["liveliness"] == found.liveliness.name.lower() == "automatic"
            for key, d in (("deadline", found.deadline), ("lifespan", found.lifespan),
                           ("liveliness_lease_duration", found.liveliness_lease_duration)):
                assert q[key]["sec"] * 10**9 + q[key]["nsec"] == d.nanoseconds, key
            assert q["history"] == "keep_last" and q["depth"] == pub.qos_profile.depth
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def test_executor_bag_is_read_by_stock_tools(procs, client, tmp_path):
    from rclpy.serialization import deserialize_message

    procs.python("executor", "-m", "rcdpr_planner.executor_node", "--ros-args",
                 "-p", f"robot:={CASE}", "-p", f"bag_dir:={tmp_path / 'bags'}")
    procs.wait_for_log("executor", "executor ready", timeout=60)
    procs.python("pulley", "-m", "rcdpr_planner.sim_pulley_driver", "--ros-args",
                 "-p", "delay:=0.05")
    procs.wait_for_log("pulley", "sim pulley driver ready", timeout=60)
    # QoS as DDS discovery reports the executor's publishers (before the task ends)
    discovered = {}
    deadline = time.monotonic() + 20
    while len(discovered) < 3 and time.monotonic() < deadline:
        for t in (B.TOPIC_PLAN, B.TOPIC_POSE, B.TOPIC_JOINTS):
            infos = [i for i in client.node.get_publishers_info_by_topic(t)
                     if i.node_name == "rcdpr_executor" or "executor" in i.node_name]
            if infos:
                discovered[t] = infos[0].qos_profile
        time.sleep(0.1)
    assert len(discovered) == 3, discovered
    proc = procs.python("client", str(PEERS / "exec_client.py"), "--steps", "3", "--points",
                        "4", "--rate", "50")
    assert proc.wait(90) == 0, procs.log("client")
    line = [ln for ln in procs.log("client").splitlines() if ln.startswith("RESULT ")][-1]
    (res,) = json.loads(line[len("RESULT "):])
    assert res["error_code"] == 0, res

    stock = stock_read(res["bag_path"])
    topics = {t for t, *_ in stock}
    assert {B.TOPIC_PLAN, B.TOPIC_REQUEST, B.TOPIC_ACK, B.TOPIC_POSE, B.TOPIC_JOINTS} <= topics
    types = _rclpy_types()
    for topic, msgtype, _, msg, data in stock:
        back = deserialize_message(data, types[msgtype])        # rclpy decodes every one
        if msgtype == "sensor_msgs/msg/JointState":
            np.testing.assert_array_equal(back.position, msg.position)
            np.testing.assert_array_equal(back.effort, msg.effort)
        elif msgtype == "geometry_msgs/msg/PoseStamped":
            assert back.pose.position.x == msg.pose.position.x
    meta = yaml.safe_load((Path(res["bag_path"]) / "metadata.yaml").read_text())
    info = meta["rosbag2_bagfile_information"]
    assert info["ros_distro"] == "jazzy"
    recorded = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
                for t in info["topics_with_message_count"]}
    for topic, found in discovered.items():
        (q,) = recorded[topic]
        assert (q["reliability"], q["durability"]) == (found.reliability.name.lower(),
                                                       found.durability.name.lower()), topic
