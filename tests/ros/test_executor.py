"""Executor node across processes: handshake, streaming, bags, and the failure paths.

Every node is its own process (executor, simulated pulley/winch drivers, an action client
peer); plans are built directly for tubular-inner (tests/ros/peers/exec_plans.py), so no map
or planner is involved. Bags are read back with the ROS-free rcdpr.execution.bag.
"""

import json
import re
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from rcdpr.execution import bag as B
from rcdpr.model import load_problem
from rcdpr.constraints.statics import cable_geometry
from rcdpr.execution.trajectory import cable_states

PEERS = Path(__file__).parent / "peers"
CASE = "tubular-inner"

pytestmark = pytest.mark.ros


def start_executor(procs, tmp_path, *params, name="executor"):
    args = ["-m", "rcdpr_planner.executor_node", "--ros-args", "-p", f"robot:={CASE}",
            "-p", f"bag_dir:={tmp_path / 'bags'}"]
    for p in params:
        args += ["-p", p]
    procs.python(name, *args)
    procs.wait_for_log(name, "executor ready", timeout=60)


def start_pulley(procs, *params, name="pulley"):
    args = ["-m", "rcdpr_planner.sim_pulley_driver", "--ros-args"]
    for p in params:
        args += ["-p", p]
    procs.python(name, *args)
    procs.wait_for_log(name, "sim pulley driver ready", timeout=60)


def run_client(procs, *args, name="client", timeout=90):
    proc = procs.python(name, str(PEERS / "exec_client.py"), *args)
    assert proc.wait(timeout) == 0, procs.log(name)
    line = [ln for ln in procs.log(name).splitlines() if ln.startswith("RESULT ")][-1]
    return json.loads(line[len("RESULT "):])


def ns(header):
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def test_executes_plan_records_bag_and_winch_agrees(procs, tmp_path):
    start_executor(procs, tmp_path, "ack_timeout:=10.0")
    start_pulley(procs, "delay:=0.1")
    procs.python("winch", "-m", "rcdpr_planner.sim_winch_driver", "--ros-args",
                 "-p", f"robot:={CASE}", "-p", "report_period:=0.2")
    procs.wait_for_log("winch", "sim winch driver ready", timeout=60)
    # streamed poses are volatile: the winch must be matched before the task starts
    procs.wait_for_log("winch", "sim winch driver connected", timeout=30)
    (res,) = run_client(procs, "--steps", "3", "--points", "5", "--rate", "50")
    assert res["status"] == 4 and res["error_code"] == 0, res            # SUCCEEDED
    assert res["steps_done"] == 3 and res["last_point"] == 14
    assert res["poses"] == 15 and res["poses_after_result"] == 0
    assert res["feedback_states"] == [0, 1, 2]
    # RViz markers: structure (20 tubes of the case), path, exit points, cables, platform and
    # the current configuration; the latched last array names the last step
    assert res["marker_namespaces"] == ["cables", "configuration", "exit_points", "path",
                                        "platform", "structure"]
    assert res["marker_counts"]["structure"] == 20
    assert res["last_marker_text"] == "step 2: configuration 390"

    contents = B.read_bag(res["bag_path"])
    assert contents.complete and contents.custom_data["rcdpr.outcome"] == "succeeded"
    assert contents.custom_data["rcdpr.task_id"] == "task-0"
    plans = contents.on(B.TOPIC_PLAN)
    reqs = [m.decode() for m in contents.on(B.TOPIC_REQUEST)]
    acks = [m.decode() for m in contents.on(B.TOPIC_ACK)]
    poses = contents.on(B.TOPIC_POSE)
    joints = contents.on(B.TOPIC_JOINTS)
    assert (len(plans), len(reqs), len(acks), len(poses), len(joints)) == (1, 3, 3, 15, 15)
    plan = plans[0].decode()
    # requests: step k carries steps[0..k] of the plan; the last one is the step to perform
    assert [len(r.steps) - 1 for r in reqs] == [0, 1, 2]
    assert [len(r.steps[-1].changes) for r in reqs] == [len(s.changes) for s in plan.steps]
    assert [a.step for a in acks] == [0, 1, 2] and all(a.success for a in acks)
    # order in time: plan < request k < ack k < poses of step k < request k+1
    t_req = [m.timestamp for m in contents.on(B.TOPIC_REQUEST)]
    t_ack = [m.timestamp for m in contents.on(B.TOPIC_ACK)]
    t_pose = np.array([m.timestamp for m in poses])
    assert plans[0].timestamp <= t_req[0]
    for k in range(3):
        assert t_req[k] <= t_ack[k] <= t_pose[5 * k]
        if k < 2:
            assert t_pose[5 * k + 4] <= t_req[k + 1]
    assert np.all(np.diff(t_pose) > 0)
    # bag timestamps are the header stamps; pose and joint state of a point share the stamp
    dp = [m.decode() for m in poses]
    dj = [m.decode() for m in joints]
    assert [ns(p.header) for p in dp] == list(t_pose)
    # ... and they are exactly the poses a subscriber in another process received, in order
    assert list(t_pose) == res["pose_stamps"]
    assert [ns(j.header) for j in dj] == [ns(p.header) for p in dp]
    # lengths vs the kinematics recomputed here from the recorded pose and exit points
    problem = load_problem(CASE)
    pos = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in dp])
    ep = np.array([[[e.position.x, e.position.y, e.position.z]
                    for e in sorted(plan.steps[i // 5].configuration.exit_points,
                                    key=lambda e: e.cable)] for i in range(15)])
    lengths = np.array([j.position for j in dj])
    ref = cable_geometry(ep, pos, np.eye(3), problem.robot.anchors).length
    np.testing.assert_allclose(lengths, ref, rtol=0, atol=1e-12)
    assert all(list(j.name) == [f"cable_{i}" for i in range(1, 9)] for j in dj)
    tens = np.array([j.effort for j in dj])
    np.testing.assert_allclose(tens, cable_states(problem, ep, pos).tensions, equal_nan=True)
    # the winch driver checked every joint state against its own kinematics
    deadline = time.monotonic() + 10
    while "checked=15" not in procs.log("winch") and time.monotonic() < deadline:
        time.sleep(0.1)
    stats = [ln for ln in procs.log("winch").splitlines() if "checked=15" in ln]
    assert stats and "mismatches=0" in stats[-1], procs.log("winch")


def test_timeout_failure_cancel_pause_on_one_executor(procs, tmp_path):
    """One executor; the pulley driver is replaced between the four tasks."""
    start_executor(procs, tmp_path, "ack_timeout:=1.0")

    # 1. acknowledgement timeout -> ACK_TIMEOUT, and no pose after the abort
    start_pulley(procs, "delay:=0.05", "behaviour:=silent", "from_step:=1", name="silent")
    (res,) = run_client(procs, "--steps", "3", "--points", "5", "--rate", "50",
                        "--after", "1.5", "--task-id", "timeout", name="timeout")
    assert res["status"] == 6 and res["error_code"] == 302, res          # ABORTED, ACK_TIMEOUT
    assert "step 1" in res["error_msg"] and "within 1 s" in res["error_msg"]
    assert res["steps_done"] == 1 and res["poses"] == 5
    assert res["poses_after_result"] == 0
    contents = B.read_bag(res["bag_path"])
    assert contents.complete and contents.custom_data["rcdpr.outcome"] == "aborted: 302"
    assert len(contents.on(B.TOPIC_POSE)) == 5 and len(contents.on(B.TOPIC_ACK)) == 1
    assert len(contents.on(B.TOPIC_REQUEST)) == 2
    # the last pose precedes the unanswered request: nothing moved while waiting
    assert contents.on(B.TOPIC_POSE)[-1].timestamp <= contents.on(B.TOPIC_REQUEST)[-1].timestamp
    procs.stop("silent")

    # 2. a failing pulley driver -> RECONFIGURATION_FAILED with its reason
    start_pulley(procs, "delay:=0.05", "behaviour:=fail", "from_step:=2",
                 "fail_message:=pulley 3 jammed", name="failing")
    (res,) = run_client(procs, "--steps", "3", "--points", "5", "--rate", "50",
                        "--task-id", "fail", name="fail")
    assert res["status"] == 6 and res["error_code"] == 303, res
    assert "pulley 3 jammed" in res["error_msg"] and "step 2" in res["error_msg"]
    assert res["steps_done"] == 2 and res["poses"] == 10 and res["poses_after_result"] == 0
    acks = [m.decode() for m in B.read_bag(res["bag_path"]).on(B.TOPIC_ACK)]
    assert [(a.step, a.success, a.message) for a in acks] == [
        (0, True, ""), (1, True, ""), (2, False, "pulley 3 jammed")]
    procs.stop("failing")

    # 3. cancel mid-task -> CANCELED, the bag holds exactly the streamed points
    start_pulley(procs, "delay:=0.05")
    (res,) = run_client(procs, "--steps", "3", "--points", "10", "--rate", "20",
                        "--cancel-at", "12", "--task-id", "cancel", name="cancel")
    assert res["status"] == 5 and res["error_code"] == 304, res          # CANCELED
    assert 12 <= res["last_point"] < 29 and 13 <= res["poses"] < 30
    assert res["poses_after_result"] == 0
    contents = B.read_bag(res["bag_path"])
    assert contents.custom_data["rcdpr.outcome"] == "canceled"
    assert len(contents.on(B.TOPIC_POSE)) == res["last_point"] + 1

    # 4. pause at point 3 for 1 s at 20 Hz: at most the in-flight point arrives while paused
    (res,) = run_client(procs, "--steps", "2", "--points", "10", "--rate", "20",
                        "--pause-at", "3", "--pause-for", "1.0", "--task-id", "pause",
                        name="pause")
    assert res["status"] == 4 and res["poses"] == 20, res
    assert 3 in res["feedback_states"]                                    # STATE_PAUSED
    assert res["poses_before_resume"] - res["paused_at_poses"] <= 1


def test_late_pulley_driver_still_receives_the_pending_change(procs, tmp_path):
    start_executor(procs, tmp_path, "ack_timeout:=30.0")
    client = procs.python("client", str(PEERS / "exec_client.py"), "--steps", "2",
                          "--points", "3", "--rate", "50")
    procs.wait_for_log("executor", "step 0: requested", timeout=60)
    time.sleep(0.5)                                 # the request is out, nobody listened
    start_pulley(procs, "delay:=0.05")
    assert client.wait(60) == 0, procs.log("client")
    res = json.loads([ln for ln in procs.log("client").splitlines()
                      if ln.startswith("RESULT ")][-1][7:])[0]
    assert res["status"] == 4 and res["steps_done"] == 2, res
    assert "request task=task-0 step=0" in procs.log("pulley")


def test_killed_executor_leaves_a_bag_readable_up_to_the_kill(procs, tmp_path):
    start_executor(procs, tmp_path, "ack_timeout:=10.0", "flush_period:=0.2")
    start_pulley(procs, "delay:=0.05")
    procs.python("client", str(PEERS / "exec_client.py"), "--steps", "3", "--points", "20",
                 "--rate", "10")
    log = procs.wait_for_log("executor", "step 1: requested", timeout=60)
    bag_path = re.search(r"recording bag (\S+)", log).group(1)
    time.sleep(1.0)                                 # a few poses of step 1 (10 Hz)
    procs.stop("executor", sig=signal.SIGKILL)
    contents = B.read_bag(bag_path)
    assert not contents.complete                    # marked incomplete: no metadata.yaml
    poses = [m.decode() for m in contents.on(B.TOPIC_POSE)]
    assert 20 <= len(poses) < 60                    # step 0 flushed, and part of step 1
    assert len(contents.on(B.TOPIC_PLAN)) == 1 and len(contents.on(B.TOPIC_ACK)) >= 2
    stamps = [ns(p.header) for p in poses]
    assert stamps == sorted(stamps) and stamps == [m.timestamp for m in contents.on(B.TOPIC_POSE)]
    rec = B.read_bag(B.recover_bag(bag_path, tmp_path / "recovered"))
    assert rec.complete and [m.data for m in rec.messages] == [m.data for m in contents.messages]


def test_ten_tasks_back_to_back_without_leak_then_a_bad_plan(procs, tmp_path):
    start_executor(procs, tmp_path, "ack_timeout:=10.0", "marker_rate:=50.0")
    start_pulley(procs, "delay:=0.01")
    results = run_client(procs, "--steps", "3", "--points", "20", "--rate", "500",
                         "--repeat", "10", "--after", "0.1", timeout=180)
    assert [r["status"] for r in results] == [4] * 10
    assert len({r["bag_path"] for r in results}) == 10
    rss = [float(x) for x in re.findall(r"rss_mb=([\d.]+)", procs.log("executor"))]
    assert len(rss) == 10
    print(f"executor RSS per task [MiB]: {rss}")
    assert rss[-1] - rss[2] < 8.0, rss
    first, second = run_client(procs, "--concurrent", "--steps", "2", "--points", "20",
                               "--rate", "50", name="busy")
    assert first["status"] == 4 and first["error_code"] == 0, first
    assert second["status"] == 6 and second["error_code"] == 305, second   # BUSY
    (bad,) = run_client(procs, "--bad", name="bad")
    assert bad["status"] == 6 and bad["error_code"] == 301, bad           # INVALID_PLAN
    assert "plan.steps[1]" in bad["error_msg"] and bad["poses"] == 0


def test_cell_controller_plans_executes_and_summarizes(procs, tmp_path):
    """cell_controller -> (fake) planner service -> executor -> bag -> summary + plan files."""
    procs.python("planner", str(PEERS / "exec_fake_planner.py"))
    start_executor(procs, tmp_path, "ack_timeout:=10.0")
    start_pulley(procs, "delay:=0.05")
    procs.wait_for_log("planner", "fake planner ready", timeout=60)
    out = tmp_path / "out"
    cc = procs.python("cc", "-m", "rcdpr_planner.cell_controller", "--case", CASE,
                      "--task-id", "cc-task", "--rate", "100.0", "--out", str(out))
    assert cc.wait(90) == 0, procs.log("cc")
    log = procs.log("cc")
    assert "cell controller summary: task cc-task" in log and "succeeded" in log
    s = json.loads((out / "summary.json").read_text())
    assert s["outcome"] == "succeeded" and s["n_steps"] == 3 and s["n_reconfigurations"] == 2
    assert s["exit_point_changes"] == sum(s["changes_per_step"]) and s["steps_done"] == 3
    assert (out / "plan.json").exists() and (out / "plan.yaml").exists()
    contents = B.read_bag(s["bag_path"])
    assert contents.complete and len(contents.on(B.TOPIC_POSE)) == 12
    # a planning failure is reported with the planner's code and a non-zero exit status
    cc = procs.python("cc_bad", "-m", "rcdpr_planner.cell_controller", "--case", CASE,
                      "--objective", "bad", "--out", str(tmp_path / "bad"))
    assert cc.wait(60) == 1, procs.log("cc_bad")
    assert "planning failed (code 205" in procs.log("cc_bad")


# ------------------------------------------------------------------- in-process, no rclpy.init
def _plan_msg():
    import sys
    sys.path.insert(0, str(PEERS))
    from exec_plans import make_plan
    return make_plan("p", 3, 4)


@pytest.mark.parametrize("mutate, field", [
    (lambda p: p.path_poses.clear(), "plan.path_poses"),
    (lambda p: p.steps.clear(), "plan.steps"),
    (lambda p: setattr(p.steps[1], "first_point", 5), r"plan.steps[1]"),
    (lambda p: setattr(p.steps[2], "last_point", 10), "plan.steps"),
    (lambda p: setattr(p.steps[2], "last_point", 12), r"plan.steps[2]"),
    (lambda p: p.steps[0].configuration.exit_points.pop(),
     "plan.steps[0].configuration.exit_points"),
    (lambda p: setattr(p.steps[1].configuration.exit_points[3], "cable", 9),
     "plan.steps[1].configuration.exit_points"),
    (lambda p: setattr(p.steps[1].configuration.exit_points[0].position, "x", float("nan")),
     "plan.steps"),
    (lambda p: setattr(p.path_poses[2].position, "y", float("inf")), "plan.path_poses"),
    (lambda p: p.point_configuration.pop(), "plan.point_configuration"),
])
def test_plan_arrays_rejects_malformed_plans(mutate, field):
    from rcdpr.errors import ProblemError
    from rcdpr_planner.executor_node import plan_arrays
    plan = _plan_msg()
    mutate(plan)
    with pytest.raises(ProblemError) as exc:
        plan_arrays(plan, 8)
    assert exc.value.field == field


def test_plan_arrays_lays_the_plan_out_per_point():
    from rcdpr_planner.executor_node import plan_arrays
    plan = _plan_msg()
    arr = plan_arrays(plan, 8)
    assert list(arr["step"]) == [0] * 4 + [1] * 4 + [2] * 4
    ep = np.array([[[e.position.x, e.position.y, e.position.z]
                    for e in s.configuration.exit_points] for s in plan.steps])
    np.testing.assert_array_equal(arr["step_exit_points"], ep)
    np.testing.assert_array_equal(arr["exit_points"], ep[arr["step"]])
    np.testing.assert_allclose(arr["rotations"], np.broadcast_to(np.eye(3), (12, 3, 3)))
    np.testing.assert_array_equal(arr["positions"][:, 0], [p.position.x for p in plan.path_poses])
