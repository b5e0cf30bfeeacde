"""The simulated winch driver as a process: per-tick limit checks, NaN set-points, trajectories.

This test publishes the executor's topics itself (an in-process node), so the stream is known
exactly: a slow motion between two path points at 100 Hz (within the limits), then the old
executor's stream (one path point per tick, velocity empty: ~11 m/s), a NaN set-point, a jump
injected at rest (1.25 m on one cable after a 1.6 s pause, the demo's old stream: its mean speed is
within the limit), and two JointTrajectory messages (one above the speed limit). Every
violation is also published on rcdpr/setpoint_violations. Lengths are the inverse kinematics of
the published poses, so the kinematic check must see no mismatch throughout. The driver's
summary line must report what an offline SetpointChecker reports on the same stream, and the
expected violations.
"""

import re
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from rcdpr.constraints.statics import cable_geometry
from rcdpr.execution.motion import MotionLimits
from rcdpr.execution.setpoint_check import SetpointChecker
from rcdpr.model import load_problem

PEERS = Path(__file__).parent / "peers"
CASE = "tubular-inner"

pytestmark = pytest.mark.ros


def _stats(log: str) -> dict:
    lines = [ln for ln in log.splitlines() if "winch stats:" in ln]
    return {k: float(v) for k, v in re.findall(r"(\w+)=([-+0-9.eE]+|inf|nan)", lines[-1])}


def test_winch_driver_flags_limit_violations_and_nan(procs, client):
    from builtin_interfaces.msg import Duration
    from geometry_msgs.msg import PoseStamped
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from diagnostic_msgs.msg import DiagnosticStatus
    from rcdpr_msgs.msg import ExitPointMove
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    sys.path.insert(0, str(PEERS))
    from exec_plans import make_plan

    node = client.node
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    stream = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)
    pub_req = node.create_publisher(ExitPointMove, "rcdpr/exit_point_changes", latched)
    reported = []
    node.create_subscription(DiagnosticStatus, "rcdpr/setpoint_violations", reported.append,
                             stream)
    pub_pose = node.create_publisher(PoseStamped, "rcdpr/platform_pose", stream)
    pub_js = node.create_publisher(JointState, "rcdpr/cable_states", stream)
    pub_tr = node.create_publisher(JointTrajectory, "rcdpr/cable_trajectory", stream)

    procs.python("winch", "-m", "rcdpr_planner.sim_winch_driver", "--ros-args",
                 "-p", f"robot_file:={CASE}", "-p", "report_period:=0.2", "-p", "stream_rate:=100.0")
    log = procs.wait_for_log("winch", "sim winch driver ready", timeout=60)
    problem = load_problem(CASE)
    lim = MotionLimits.from_problem(problem)
    assert f"cable limits {lim.cable_speed:.4g} m/s, {lim.cable_accel:.4g} m/s^2" in log
    procs.wait_for_log("winch", "sim winch driver connected", timeout=30)

    plan = make_plan("winch", 1, 12)
    pub_req.publish(ExitPointMove(task_id="winch", step=0, position=ExitPointMove.NO_CHANGE,
                                  cable=255, configuration=plan.steps[0].configuration))
    ep = np.array([[e.position.x, e.position.y, e.position.z]
                   for e in sorted(plan.steps[0].configuration.exit_points,
                                   key=lambda e: e.cable)])
    anchors = np.asarray(problem.robot.anchors, dtype=float)
    pts = np.array([[p.position.x, p.position.y, p.position.z] for p in plan.path_poses])

    def ik(p):
        return cable_geometry(ep, p, np.eye(3), anchors).length

    # 1. slow: from rest towards point 1 at 0.5 m/s^2 up to 0.05 m/s (cable speed <= platform
    #    speed, cable acceleration <= 0.5 m/s^2 + v^2 / l: far inside the limits)
    d = (pts[1] - pts[0]) / np.linalg.norm(pts[1] - pts[0])
    dt = 0.01
    ticks = []                                  # (t [s], position (3,), velocity (m,) or [])
    s, v = 0.0, 0.0
    for k in range(40):
        v = min(v + 0.5 * dt, 0.05)
        s += v * dt
        p = pts[0] + s * d
        h = 1e-6
        lv = (ik(p + h * d * v) - ik(p - h * d * v)) / (2 * h)   # dl/dt = dl/ds * v
        ticks.append((1.0 + k * dt, p, lv))
    # 2. the old executor: one path point per tick, velocity empty
    for i in range(2, 12):
        ticks.append((ticks[-1][0] + dt, pts[i], []))
    t_nan = ticks[-1][0] + dt
    # 4. at rest, then 1.6 s later cable 0 1.25 m longer (a slack cable at rest: kinematically
    #    allowed, but a jump no winch can follow)
    for k in range(5):
        ticks.append((t_nan + (k + 1) * dt, pts[11], np.zeros(8)))
    ticks.append((ticks[-1][0] + 1.6, pts[11], np.zeros(8), 1.25))

    ref = SetpointChecker(lim.cable_speed, lim.cable_accel, 1e-3, tick=0.01)
    jumps_before = None
    for i_tick, (t, p, lv, *extra) in enumerate(ticks):
        if i_tick == 40 + 10:                                   # the NaN set-point
            js = JointState(name=[f"cable_{i}" for i in range(1, 9)],
                            position=[float("nan")] * 8)
            js.header.stamp.sec, js.header.stamp.nanosec = int(t_nan), \
                int(round((t_nan % 1) * 1e9))
            pub_js.publish(js)
            ref.tick(int(t_nan) + round((t_nan % 1) * 1e9) * 1e-9, [np.nan] * 8)
            jumps_before = ref.stats.jumps
        stamp = int(round(t * 1e9))
        ps = PoseStamped()
        ps.header.stamp.sec, ps.header.stamp.nanosec = stamp // 10**9, stamp % 10**9
        ps.pose.position.x, ps.pose.position.y, ps.pose.position.z = (float(x) for x in p)
        ps.pose.orientation.w = 1.0
        lengths = ik(p)
        if extra:
            lengths[0] += extra[0]
        tens = np.full(8, 0.5 * (problem.robot.tension_min[0] + problem.robot.tension_max[0]))
        pub_pose.publish(ps)
        pub_js.publish(JointState(header=ps.header, name=[f"cable_{i}" for i in range(1, 9)],
                                  position=list(lengths), velocity=list(lv),
                                  effort=list(tens)))
        ref.tick(stamp * 1e-9, lengths, lv, tens)
        time.sleep(0.002)
    # 5. trajectories: one within the limits, one with a point at 3 m/s
    for vmax in (1.0, 3.0):
        pts_tr = [JointTrajectoryPoint(positions=list(ik(pts[0]) + 0.01 * k),
                                       velocities=[min(vmax, 0.5 * k)] * 8,
                                       accelerations=[0.5] * 8,
                                       time_from_start=Duration(sec=k))
                  for k in range(8)]
        pub_tr.publish(JointTrajectory(joint_names=[f"cable_{i}" for i in range(1, 9)],
                                       points=pts_tr))
        ref.trajectory(np.arange(8.0), [p.positions for p in pts_tr],
                       [p.velocities for p in pts_tr], [p.accelerations for p in pts_tr])

    n = len(ticks) + 1
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        log = procs.log("winch")
        if "winch stats" in log and _stats(log).get("ticks") == n and \
                _stats(log).get("trajectory_points") == 16:
            break
        time.sleep(0.1)
    st = _stats(procs.log("winch"))
    assert st["ticks"] == n and st["trajectory_points"] == 16, procs.log("winch")
    # what an offline checker says on the same stream ...
    r = ref.stats
    assert (st["speed_violations"], st["accel_violations"], st["nonfinite"],
            st["trajectory_violations"]) == (r.speed_violations, r.accel_violations,
                                             r.nonfinite, r.trajectory_violations)
    # ... and what we know of the stream: the slow part is clean, every fast tick is flagged
    assert r.speed_violations >= 10 and r.nonfinite == 1 and r.trajectory_violations == 3
    # the injected jump: flagged as one (its mean speed, 0.78 m/s, is not a speed violation)
    assert st["jumps"] == r.jumps == jumps_before + 1 and st["max_step_m"] >= 1.25
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and not any("stepped 1.25 m" in d.message
                                                  for d in reported):
        time.sleep(0.05)                                 # spun by the client's thread
    assert any("stepped 1.25 m" in d.message and d.level == DiagnosticStatus.ERROR
               for d in reported)
    assert st["max_speed_mps"] > 5.0
    clean = SetpointChecker(lim.cable_speed, lim.cable_accel, 1e-3)
    for t, p, lv in ticks[:40]:
        clean.tick(t, ik(p), lv, segment=1)
    assert clean.stats.speed_violations == clean.stats.accel_violations == 0
    # kinematics unaffected: every joint state matched its pose
    assert st["mismatches"] == 0 and st["checked"] == len(ticks)
    # ... where a cable shorter than taut at rest (pulling on the platform) is one
    from rcdpr_planner.sim_winch_driver import kinematic_error
    taut = ik(pts[11])
    assert kinematic_error(taut + np.r_[1.25, np.zeros(7)], taut, True) == 0.0
    assert kinematic_error(taut + np.r_[1.25, np.zeros(7)], taut, False) == pytest.approx(1.25)
    assert kinematic_error(taut - np.r_[0.01, np.zeros(7)], taut, True) == pytest.approx(0.01)
    assert kinematic_error(taut + np.r_[0.5, 0.5, np.zeros(6)], taut, True) == pytest.approx(0.5)
    assert "set-point violation" in procs.log("winch")
    assert "trajectory points violate the cable limits" in procs.log("winch")


def test_the_simulated_drivers_stop_cleanly_on_sigint(procs):
    """Both drivers run through rcdpr_ros.node.serve: SIGINT ends them with status 0 within 2 s,
    the winch driver's last stats line written at exit."""
    import signal
    procs.python("winch", "-m", "rcdpr_planner.sim_winch_driver", "--ros-args",
                 "-p", f"robot_file:={CASE}", "-p", "report_period:=3600.0")
    procs.python("pulley", "-m", "rcdpr_planner.sim_pulley_driver", "--ros-args",
                 "-p", f"robot_file:={CASE}")
    for name in ("winch", "pulley"):
        procs.wait_for_log(name, f"sim_{name}_driver ready", timeout=60)
    assert "winch stats:" not in procs.log("winch")
    for name in ("winch", "pulley"):
        t0 = time.monotonic()
        assert procs.stop(name, signal.SIGINT, timeout=30.0) == 0, procs.log(name)
        took = time.monotonic() - t0
        assert took < 2.0, (name, took)
        print(f"\nsim {name} driver stopped {took:.2f} s after SIGINT")
    assert _stats(procs.log("winch"))["checked"] == 0
