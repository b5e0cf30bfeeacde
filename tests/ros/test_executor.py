"""Executor node across processes: handshake, streaming, bags, and the failure paths.

Every node is its own process (executor, simulated pulley/winch drivers, an action client
peer); plans are built directly for tubular-inner (tests/ros/peers/exec_plans.py), so no map
or planner is involved. Bags are read back with the ROS-free rcdpr.bag.
"""

import json
import re
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from rcdpr.execution import bag as B
from rcdpr.execution import plan_layout as PL
from rcdpr.execution.motion import MotionLimits
from rcdpr.model import load_problem
from rcdpr.constraints.statics import cable_geometry
from rcdpr.execution.trajectory import cable_states
from rosutil import assert_parameters_described

PEERS = Path(__file__).parent / "peers"
CASE = "tubular-inner"

pytestmark = pytest.mark.ros


def start_executor(procs, tmp_path, *params, name="executor"):
    args = ["-m", "rcdpr_planner.executor_node", "--ros-args", "-p", f"robot_file:={CASE}",
            "-p", f"bag_dir:={tmp_path / 'bags'}"]
    for p in params:
        args += ["-p", p]
    procs.python(name, *args)
    procs.wait_for_log(name, "executor ready", timeout=60)


def start_pulley(procs, *params, name="pulley"):
    args = ["-m", "rcdpr_planner.sim_pulley_driver", "--ros-args", "-p", f"robot_file:={CASE}"]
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


def expected_stream(plan, rate, problem=None):
    """The task the executor prepares for a (decoded) plan at ``rate`` (no supports declared)
    and ``[(step, StepSetpoints)]`` in the order it streams them (test_execution_session)."""
    from rcdpr.app import execution as X
    from test_execution_session import streamed

    problem = problem or load_problem(CASE)
    pos = [(p.position.x, p.position.y, p.position.z) for p in plan.path_poses]
    quat = [(p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w)
            for p in plan.path_poses]
    steps = [(s.first_point, s.last_point, [e.cable for e in s.configuration.exit_points],
              [(e.position.x, e.position.y, e.position.z) for e in s.configuration.exit_points])
             for s in plan.steps]
    lay = PL.layout_plan(pos, quat, steps, len(plan.point_configuration), 8)
    task = X.prepare_task(problem, plan.robot_id, lay,
                          [s.configuration.index for s in plan.steps],
                          MotionLimits.from_problem(problem), 1.0 / rate)
    return task, streamed(task)


def first_payout(plan, rate, k):
    """``(set-points streamed before step k's first pay-out, its length)``."""
    task, blocks = expected_stream(plan, rate)
    pay = task.reconfigurations[k].ramps[0][0]
    i = next(i for i, (_, sp) in enumerate(blocks) if sp is pay)
    return sum(len(sp.samples) for _, sp in blocks[:i]), len(pay.samples)


def moved(plan, k):
    return len(plan.steps[k].changes) if k else 0


def test_executes_plan_records_bag_and_winch_agrees(procs, tmp_path):
    start_executor(procs, tmp_path, "ack_timeout:=10.0")
    start_pulley(procs, "delay:=0.05")
    procs.python("winch", "-m", "rcdpr_planner.sim_winch_driver", "--ros-args",
                 "-p", f"robot_file:={CASE}", "-p", "report_period:=0.2")
    procs.wait_for_log("winch", "sim winch driver ready", timeout=60)
    # streamed poses are volatile: the winch must be matched before the task starts
    procs.wait_for_log("winch", "sim winch driver connected", timeout=30)
    (res,) = run_client(procs, "--steps", "3", "--points", "5", "--rate", "50")
    assert res["status"] == 4 and res["error_code"] == 0, res            # SUCCEEDED
    assert res["steps_done"] == 3 and res["last_point"] == 14
    assert res["poses_after_result"] == 0
    assert res["feedback_states"] == [0, 1, 2, 4]           # 4: SUPPORTING (asked at the hand-over)
    # RViz markers: structure (20 tubes of the case, each a cylinder and two end caps) and their
    # labels, path, exit points, cables, platform and the current configuration; the latched
    # last array names the last step
    assert res["marker_namespaces"] == ["cables", "configuration", "exit_points",
                                        "obstacle_labels", "path", "platform", "structure",
                                        "structure_caps"]
    assert res["marker_counts"]["structure"] == res["marker_counts"]["obstacle_labels"] == 20
    assert res["marker_counts"]["structure_caps"] == 40
    assert res["last_marker_text"] == "step 2: configuration 390"

    contents = B.read_bag(res["bag_path"])
    cd = contents.custom_data
    assert contents.complete and cd["rcdpr.outcome"] == "succeeded"
    assert cd["rcdpr.task_id"] == "task-0" and cd["rcdpr.joint_kind"] == "length"
    assert float(cd["rcdpr.cable_speed_limit"]) == pytest.approx(2.356, abs=1e-3)
    assert float(cd["rcdpr.platform_speed_limit"]) == 0.5
    assert float(cd["rcdpr.drum_radius"]) == 0.075 and float(cd["rcdpr.gearbox_ratio"]) == 10
    plans = contents.on(B.TOPIC_PLAN)
    plan = plans[0].decode()
    task, blocks = expected_stream(plan, 50.0)
    # the run time covers the planned motion and the reconfigurations
    assert res["motion_time"] == pytest.approx(task.motion.motion_time)
    assert res["run_time"] >= res["motion_time"] + res["reconfiguration_time"] - 0.1
    recs = [r for r in task.reconfigurations if r is not None]
    assert res["reconfiguration_time"] >= sum(r.planned_time for r in recs) - 1e-6
    # the cell was asked to confirm a support before every reconfiguration that needs one
    need = [r.step for r in recs if r.supported]
    assert len(res["support_asked"]) == len(need)
    reqs = [m.decode() for m in contents.on(B.TOPIC_REQUEST)]
    acks = [m.decode() for m in contents.on(B.TOPIC_ACK)]
    poses = contents.on(B.TOPIC_POSE)
    joints = contents.on(B.TOPIC_JOINTS)
    trajs = [m.decode() for m in contents.on("/rcdpr/cable_trajectory")]
    n = [len(sp.samples) for _, sp in blocks]
    assert res["poses"] == sum(n) and len(poses) == len(joints) == sum(n)
    # one ExitPointMove and one ack per pulley move, in the safe order (step 0: confirm the
    # configuration), with the lengths and duration of the move
    moves = [mv for r in recs for mv in r.moves]
    assert (len(plans), len(reqs), len(acks), len(trajs)) == (1, 1 + len(moves),
                                                             1 + len(moves), len(blocks))
    assert reqs[0].step == 0 and reqs[0].position == reqs[0].NO_CHANGE
    for r, mv in zip(reqs[1:], moves):
        assert (r.step, r.position, r.cable) == (mv.step, mv.position, mv.cable)
        assert r.n_moves == len(plan.steps[mv.step].changes)
        assert (r.length_before, r.length_payout, r.length_after) == pytest.approx(
            (mv.length_before, mv.length_payout, mv.length_after))
        d = r.expected_duration
        assert d.sec + 1e-9 * d.nanosec == pytest.approx(mv.travel_time, abs=1e-9)
        assert r.platform_supported == (mv.step in need)
        after = {e.cable: (e.position.x, e.position.y, e.position.z)
                 for e in r.configuration.exit_points}
        np.testing.assert_allclose(after[mv.cable], mv.exit_to)
    assert [(a.step, a.cable) for a in acks] == [(0, 255)] + [(mv.step, mv.cable)
                                                             for mv in moves]
    assert all(a.success for a in acks)
    # order in time: the pay-out is streamed before its request, the take-up after its ack
    t_req = [m.timestamp for m in contents.on(B.TOPIC_REQUEST)][1:]
    t_ack = [m.timestamp for m in contents.on(B.TOPIC_ACK)][1:]
    t_pose = np.array([m.timestamp for m in poses])
    first = np.r_[0, np.cumsum(n)[:-1]]
    ramp_blocks = [(i, sp) for i, (_, sp) in enumerate(blocks)
                   for r in recs for pay, take in r.ramps if sp is pay or sp is take]
    pay_i = [i for i, (_, sp) in enumerate(blocks) for r in recs for pay, _ in r.ramps
             if sp is pay]
    for i, tr, ta in zip(pay_i, t_req, t_ack):
        assert t_pose[first[i] + n[i] - 1] <= tr <= ta <= t_pose[first[i + 1]]
    assert plans[0].timestamp <= t_pose[0] and np.all(np.diff(t_pose) > 0)
    # bag timestamps are the header stamps; pose and joint state of a sample share the stamp
    dp = [m.decode() for m in poses]
    dj = [m.decode() for m in joints]
    assert [ns(p.header) for p in dp] == list(t_pose)
    assert list(t_pose) == res["pose_stamps"]       # what a subscriber in another process got
    assert [ns(j.header) for j in dj] == [ns(p.header) for p in dp]
    # the streamed set-points are the samples of the steps, ramps and detours, in order
    pos = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in dp])
    np.testing.assert_allclose(pos, np.vstack([sp.samples.position for _, sp in blocks]),
                               atol=1e-12)
    lengths = np.array([j.position for j in dj])
    vel = np.array([j.velocity for j in dj])
    np.testing.assert_allclose(lengths, np.vstack([sp.samples.length for _, sp in blocks]),
                               atol=1e-12)
    np.testing.assert_allclose(vel, np.vstack([sp.samples.cable_velocity for _, sp in blocks]),
                               atol=1e-12)
    # continuous: no cable steps more than v_max x tick between consecutive set-points
    v_max = float(cd["rcdpr.cable_speed_limit"])
    assert np.abs(np.diff(lengths, axis=0)).max() <= v_max / 50.0 + 1e-9
    # on the path: lengths vs the kinematics recomputed here from the recorded pose and the
    # step's exit points; tensions vs the min-norm distribution there; ramps carry no tension
    problem = load_problem(CASE)
    ramp_rows = np.zeros(len(dp), bool)
    for i, _ in ramp_blocks:
        ramp_rows[first[i]:first[i] + n[i]] = True
    assert all(len(dj[j].effort) == 0 for j in np.flatnonzero(ramp_rows))
    for i, (k, sp) in enumerate(blocks):
        if any(sp is x for x in task.setpoints):
            sel = slice(first[i], first[i] + n[i])
            ep = np.broadcast_to(task.layout.step_exit_points[k], (n[i], 8, 3))
            ref = cable_geometry(ep, pos[sel], np.eye(3), problem.robot.anchors).length
            np.testing.assert_allclose(lengths[sel], ref, rtol=0, atol=1e-12)
            np.testing.assert_allclose(np.array([dj[j].effort for j in range(first[i],
                                                                             first[i] + n[i])]),
                                       cable_states(problem, ep, pos[sel]).tensions)
    assert all(list(j.name) == [f"cable_{i}" for i in range(8)] for j in dj)
    # limits at every tick; at rest at both ends of every block
    assert np.abs(vel).max() <= v_max
    for i in range(len(blocks)):
        assert np.all(vel[first[i]] == 0) and np.all(vel[first[i] + n[i] - 1] == 0)
    # the trajectories: one per block, every sample, times from its start, at rest at the end
    for i, tr in enumerate(trajs):
        s = blocks[i][1].samples
        assert list(tr.joint_names) == [f"cable_{c}" for c in range(8)]
        assert len(tr.points) == n[i]
        t = [p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in tr.points]
        np.testing.assert_allclose(t, s.time - s.time[0], atol=1e-9)
        np.testing.assert_allclose([p.accelerations for p in tr.points], s.cable_acceleration,
                                   atol=1e-12)
        assert np.all(np.array(tr.points[-1].velocities) == 0)
    # the winch driver checked every joint state: no mismatch, no jump, nothing reported
    deadline = time.monotonic() + 10
    while f"checked={sum(n)}" not in procs.log("winch") and time.monotonic() < deadline:
        time.sleep(0.1)
    stats = [ln for ln in procs.log("winch").splitlines() if f"checked={sum(n)}" in ln]
    assert stats and "mismatches=0" in stats[-1], procs.log("winch")
    assert " jumps=0 " in stats[-1] and "speed_violations=0" in stats[-1], stats[-1]
    assert res["setpoint_violations"] == 0 and res["setpoint_report"] == ""


def _joints(contents):
    return np.array([m.decode().velocity for m in contents.on(B.TOPIC_JOINTS)])


def test_timeout_failure_cancel_pause_on_one_executor(procs, tmp_path):
    """One executor; the pulley driver is replaced between the four tasks."""
    start_executor(procs, tmp_path, "ack_timeout:=1.0", "pulley_speed:=100.0")

    # 1. acknowledgement timeout -> ACK_TIMEOUT, and no pose after the abort
    start_pulley(procs, "delay:=0.05", "behaviour:=silent", "from_step:=1", name="silent")
    (res,) = run_client(procs, "--steps", "3", "--points", "5", "--rate", "50",
                        "--after", "1.5", "--task-id", "timeout", name="timeout")
    assert res["status"] == 6 and res["error_code"] == 302, res          # ABORTED, ACK_TIMEOUT
    assert "step 1" in res["error_msg"] and re.search(
        r"within 1\.\d+ s; the pulley did not move, its cable paid out to", res["error_msg"])
    contents = B.read_bag(res["bag_path"])
    plan = contents.on(B.TOPIC_PLAN)[0].decode()
    before, pay = first_payout(plan, 50.0, 1)
    n0 = before + pay                             # step 0 and the first pay-out of step 1
    assert res["steps_done"] == 1 and res["poses"] == n0
    assert res["poses_after_result"] == 0
    assert contents.complete and contents.custom_data["rcdpr.outcome"] == "aborted: 302"
    assert len(contents.on(B.TOPIC_POSE)) == n0 and len(contents.on(B.TOPIC_ACK)) == 1
    assert len(contents.on(B.TOPIC_REQUEST)) == 2       # step 0, the first change of step 1
    # the last pose precedes the unanswered request, at rest: nothing moved while waiting
    assert contents.on(B.TOPIC_POSE)[-1].timestamp <= contents.on(B.TOPIC_REQUEST)[-1].timestamp
    assert np.all(_joints(contents)[-1] == 0)
    procs.stop("silent")

    # 2. a failing pulley driver -> RECONFIGURATION_FAILED with its reason
    start_pulley(procs, "delay:=0.05", "behaviour:=fail", "from_step:=2",
                 "fail_message:=pulley 3 jammed", name="failing")
    (res,) = run_client(procs, "--steps", "3", "--points", "5", "--rate", "50",
                        "--task-id", "fail", name="fail")
    assert res["status"] == 6 and res["error_code"] == 303, res
    assert "pulley 3 jammed" in res["error_msg"] and "step 2" in res["error_msg"]
    contents = B.read_bag(res["bag_path"])
    plan = contents.on(B.TOPIC_PLAN)[0].decode()
    before, pay = first_payout(plan, 50.0, 2)
    assert res["steps_done"] == 2 and res["poses_after_result"] == 0
    assert res["poses"] == before + pay           # up to the first pay-out of step 2
    acks = [m.decode() for m in contents.on(B.TOPIC_ACK)]
    assert [(a.step, a.success) for a in acks] == [(0, True)] + [(1, True)] * moved(plan, 1) + [
        (2, False)]
    assert acks[-1].message == "pulley 3 jammed"
    procs.stop("failing")

    # 3. cancel mid-task -> CANCELED at the next stop: the last set-point is at rest
    start_pulley(procs, "delay:=0.05")
    (res,) = run_client(procs, "--steps", "3", "--points", "10", "--rate", "20",
                        "--cancel-at", "12", "--task-id", "cancel", name="cancel")
    assert res["status"] == 5 and res["error_code"] == 304, res          # CANCELED
    assert 12 <= res["last_point"] < 29 and res["poses_after_result"] == 0
    contents = B.read_bag(res["bag_path"])
    assert contents.custom_data["rcdpr.outcome"] == "canceled"
    assert len(contents.on(B.TOPIC_POSE)) == res["poses"]
    assert np.all(_joints(contents)[-1] == 0)
    # the controllers were told to hold: the last trajectory has no points
    assert len(contents.on("/rcdpr/cable_trajectory")[-1].decode().points) == 0

    # 4. pause at point 3 for 4 s: the platform goes on to its next stop (the end of the step,
    # 2-3 s later) and holds there until resumed
    (res,) = run_client(procs, "--steps", "2", "--points", "10", "--rate", "20",
                        "--pause-at", "3", "--pause-for", "4.0", "--task-id", "pause",
                        name="pause")
    assert res["status"] == 4, res
    assert 3 in res["feedback_states"]                                    # STATE_PAUSED
    contents = B.read_bag(res["bag_path"])
    plan = contents.on(B.TOPIC_PLAN)[0].decode()
    assert res["poses"] == sum(len(sp.samples) for _, sp in expected_stream(plan, 20.0)[1])
    t = np.array([m.timestamp for m in contents.on(B.TOPIC_POSE)]) * 1e-9
    gap = int(np.argmax(np.diff(t)))
    assert np.diff(t)[gap] > 1.0                                          # the pause
    assert np.all(_joints(contents)[gap] == 0)                            # held at rest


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
    time.sleep(2.0)                                 # the changes of step 1, a few poses
    procs.stop("executor", sig=signal.SIGKILL)
    contents = B.read_bag(bag_path)
    assert not contents.complete                    # marked incomplete: no metadata.yaml
    poses = [m.decode() for m in contents.on(B.TOPIC_POSE)]
    plan = contents.on(B.TOPIC_PLAN)[0].decode()
    n = [len(sp.samples) for _, sp in expected_stream(plan, 10.0)[1]]
    assert n[0] <= len(poses) < sum(n)              # step 0 flushed, and part of step 1
    assert len(contents.on(B.TOPIC_ACK)) >= 2
    stamps = [ns(p.header) for p in poses]
    assert stamps == sorted(stamps) and stamps == [m.timestamp for m in contents.on(B.TOPIC_POSE)]
    rec = B.read_bag(B.recover_bag(bag_path, tmp_path / "recovered"))
    assert rec.complete and [m.data for m in rec.messages] == [m.data for m in contents.messages]


def test_ten_tasks_back_to_back_without_leak_then_refusals(procs, tmp_path):
    start_executor(procs, tmp_path, "ack_timeout:=10.0", "marker_rate:=50.0",
                   "pulley_speed:=100.0")
    start_pulley(procs, "delay:=0.01")
    # two steps: one reconfiguration (its winch ramps take ~1 s a move) per task
    results = run_client(procs, "--steps", "2", "--points", "3", "--rate", "500",
                         "--repeat", "10", "--after", "0.1", timeout=420)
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
    # refused before anything moves: no pose, no bag
    for args, code, text in (
            (["--bad"], 301, "plan.steps[1]"),                                 # INVALID_PLAN
            (["--robot", "tubular-outer"], 306, "plan.robot_id"),              # WRONG_ROBOT
            (["--non-finite"], 307, "plan.path_poses: contains non-finite")):  # NON_FINITE
        (bad,) = run_client(procs, *args, name=f"refused{code}")
        assert bad["status"] == 6 and bad["error_code"] == code, bad
        assert text in bad["error_msg"] and bad["poses"] == 0 and bad["bag_path"] == "", bad


def test_cell_controller_plans_executes_and_summarizes(procs, tmp_path):
    """cell_controller -> (fake) planner service -> executor -> bag -> summary + plan files."""
    procs.python("planner", str(PEERS / "exec_fake_planner.py"))
    start_executor(procs, tmp_path, "ack_timeout:=10.0", "pulley_speed:=100.0")
    start_pulley(procs, "delay:=0.05")
    procs.wait_for_log("planner", "fake planner ready", timeout=60)
    out = tmp_path / "out"
    # supports declared at every path point (offset 0): a fixture wherever the platform stops
    cc = procs.python("cc", "-m", "rcdpr_planner.cell_controller", "--case", CASE,
                      "--task-id", "cc-task", "--rate", "100.0", "--out", str(out),
                      "--supports-along-path", "0,0,0")
    assert cc.wait(90) == 0, procs.log("cc")
    log = procs.log("cc")
    assert "cell controller summary: task cc-task" in log and "succeeded" in log
    s = json.loads((out / "summary.json").read_text())
    assert s["outcome"] == "succeeded" and s["n_steps"] == 3 and s["n_reconfigurations"] == 2
    assert s["exit_point_changes"] == sum(s["changes_per_step"]) and s["steps_done"] == 3
    assert (out / "plan.json").exists() and (out / "plan.yaml").exists()
    contents = B.read_bag(s["bag_path"])
    plan = contents.on(B.TOPIC_PLAN)[0].decode()
    assert s["reconfiguration_time_s"] > 0 and s["motion_time_s"] > 0
    assert s["setpoint_violations"] == 0 and all(s["support_confirmations"])
    assert "reconfigurations" in log and "set-point violations" in log
    # one line per reconfiguration, naming the configurations and the cables that move
    import re
    said = re.findall(r": reconfiguration (\d+)/(\d+), configuration (\d+) -> (\d+), (\d+) cables? "
                      r"moves?$", log, re.M)
    assert [(int(r), int(c)) for r, _, _, c, _ in said] == [
        (r + 1, cfg) for r, cfg in enumerate(s["configurations"][1:])], said
    assert [int(n) for *_, n in said] == s["changes_per_step"][1:], said
    assert contents.complete and len(contents.on(B.TOPIC_POSE)) == sum(
        len(sp.samples) for _, sp in expected_stream(plan, 100.0)[1])
    # a planning failure is reported with the planner's code and a non-zero exit status
    cc = procs.python("cc_bad", "-m", "rcdpr_planner.cell_controller", "--case", CASE,
                      "--objective", "bad", "--out", str(tmp_path / "bad"))
    assert cc.wait(60) == 1, procs.log("cc_bad")
    assert "planning failed (code 205" in procs.log("cc_bad")


# ------------------------------------------------------------------- in-process, no rclpy.init
def test_move_request_carries_one_move_and_the_exit_points_after_it():
    import sys
    sys.path.insert(0, str(PEERS))
    from exec_plans import make_plan
    from rclpy.time import Time
    from rcdpr.app.execution import Change
    from rcdpr.execution.pulley_move import plan_moves
    from rcdpr_planner.executor_io import move_request
    plan = make_plan("p", 3, 4)
    after = np.arange(24.0).reshape(8, 3)
    problem = load_problem(CASE)
    ep = np.array([[(e.position.x, e.position.y, e.position.z)
                    for e in sorted(s.configuration.exit_points, key=lambda e: e.cable)]
                   for s in plan.steps])
    (mv,) = plan_moves(problem.robot.anchors, [0.0, 0.0, 1.0], np.eye(3), ep[1], ep[2], [3],
                       MotionLimits.from_problem(problem), step=2)
    req = move_request(plan, 2, "t", Time(nanoseconds=5), "base",
                       Change(3, np.zeros(3), np.ones(3), after, mv, True), 1, 4)
    assert (req.task_id, req.step, req.position, req.n_moves, req.cable) == ("t", 2, 1, 4, 3)
    assert (req.to_position.x, req.from_position.x) == (1.0, 0.0) and req.platform_supported
    assert (req.length_before, req.length_payout, req.length_after) == (
        mv.length_before, mv.length_payout, mv.length_after)
    d = req.expected_duration
    assert d.sec + 1e-9 * d.nanosec == pytest.approx(mv.travel_time, abs=1e-9)
    got = {e.cable: (e.position.x, e.position.y, e.position.z)
           for e in req.configuration.exit_points}
    assert got == {i: tuple(after[i]) for i in range(8)}
    assert req.configuration.index == plan.steps[2].configuration.index
    assert [e.position.x for e in plan.steps[2].configuration.exit_points] != list(after[:, 0])
    whole = move_request(plan, 0, "t", Time(nanoseconds=5), "base")
    assert whole.position == whole.NO_CHANGE and whole.cable == 255
    assert whole.configuration == plan.steps[0].configuration and whole.header.stamp.nanosec == 5


def test_every_executor_and_driver_parameter_is_described_typed_and_ranged(tmp_path):
    """Description with a unit, the declared type, a range for numbers; rclpy enforces them."""
    import rclpy
    from rclpy.parameter import Parameter

    from rcdpr_planner.executor_node import ExecutorNode
    from rcdpr_planner.sim_pulley_driver import SimPulleyDriver
    from rcdpr_planner.sim_winch_driver import SimWinchDriver
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        for cls in (ExecutorNode, SimPulleyDriver, SimWinchDriver):
            node = cls(context=ctx)
            assert_parameters_described(node, min_count=4)
            if cls is ExecutorNode:
                assert node.get_parameter("joint_names").value == [f"cable_{i}" for i in
                                                                   range(8)]
                assert not node.set_parameters([Parameter("rate", value=0.0)])[0].successful
                assert node.set_parameters([Parameter("rate", value=250.0)])[0].successful
                assert not node.set_parameters([Parameter("joint_kind",
                                                          value="drum_angle")])[0].successful
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def test_a_long_task_id_still_names_a_bag_the_file_system_takes(tmp_path):
    """A 5 kB task id (once an OSError "File name too long" as UNKNOWN): the name is cut and
    ends with a hash of the whole id; two ids differing at the end get two bags."""
    from geometry_msgs.msg import PoseStamped
    from rcdpr.model.files import MAX_STEM
    from rcdpr_planner.executor_io import open_bag
    names = []
    for tail in ("a", "b"):
        rec = open_bag(tmp_path, "t" * 5000 + tail, {"/p": PoseStamped}, {}, {})
        rec.close("succeeded")
        names.append(rec.path.name)
        assert len(rec.path.name.encode()) < 255 and rec.path.is_dir()
    assert names[0][:MAX_STEM] != names[1][:MAX_STEM]
