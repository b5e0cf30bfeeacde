"""Test peer: sends ExecutePlan goals (plans of exec_plans.py), prints RESULT <json>.

Options: --steps/--points (plan size), --rate, --repeat (tasks back to back),
--cancel-at (cancel when feedback reaches this path index), --pause-at/--pause-for (pause via
rcdpr/pause), --bad (a plan whose steps leave a gap), --robot (a plan stamped with the robot id
of another case), --non-finite (a NaN path pose), --support yes|no|none (how it answers
rcdpr/confirm_support; none: no service). Also counts platform poses received,
and those received after the result arrived (must be 0 after an abort).
"""

import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import rclpy  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rcdpr_msgs.action import ExecutePlan  # noqa: E402
from rclpy.qos import DurabilityPolicy  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402
from std_srvs.srv import SetBool, Trigger  # noqa: E402

from exec_plans import make_plan  # noqa: E402


def spin_until(node, cond, timeout):
    deadline = time.monotonic() + timeout
    while not cond() and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.02)
    return cond()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--steps', type=int, default=3)
    ap.add_argument('--points', type=int, default=5)
    ap.add_argument('--rate', type=float, default=50.0)
    ap.add_argument('--repeat', type=int, default=1)
    ap.add_argument('--cancel-at', type=int, default=-1)
    ap.add_argument('--pause-at', type=int, default=-1)
    ap.add_argument('--pause-for', type=float, default=1.0)
    ap.add_argument('--bad', action='store_true')
    ap.add_argument('--robot', default='', help='stamp the plan with this case\'s robot id')
    ap.add_argument('--non-finite', action='store_true')
    ap.add_argument('--after', type=float, default=1.0, help='listen after the result [s]')
    ap.add_argument('--task-id', default='task')
    ap.add_argument('--support', default='yes', choices=('yes', 'no', 'none'))
    ap.add_argument('--concurrent', action='store_true',
                    help='send a second goal while the first runs; report both results')
    a = ap.parse_args()

    rclpy.init()
    node = Node('exec_client')
    poses = []
    stamps = []

    def on_pose(m):
        poses.append(time.monotonic())
        stamps.append(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec)

    node.create_subscription(PoseStamped, 'rcdpr/platform_pose', on_pose,
                             QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    markers = []
    node.create_subscription(MarkerArray, 'rcdpr/markers', markers.append,
                             QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                        durability=DurabilityPolicy.TRANSIENT_LOCAL))
    asked = []

    def on_support(request, response):
        asked.append(len(poses))
        response.success = a.support == 'yes'
        response.message = 'test: supported' if response.success else 'test: no support here'
        return response

    if a.support != 'none':
        node.create_service(Trigger, 'rcdpr/confirm_support', on_support)
    client = ActionClient(node, ExecutePlan, 'rcdpr/execute_plan')
    pause = node.create_client(SetBool, 'rcdpr/pause')
    out = []
    try:
        if not client.wait_for_server(timeout_sec=30.0):
            print('RESULT ' + json.dumps({'error': 'no action server'}), flush=True)
            return 1
        if a.concurrent:
            futs = []
            for r in range(2):
                gf = client.send_goal_async(ExecutePlan.Goal(
                    plan=make_plan(f'{a.task_id}-c{r}', a.steps, a.points), rate=a.rate))
                spin_until(node, gf.done, 20.0)
                futs.append(gf.result().get_result_async())
                if r == 0:
                    spin_until(node, lambda: len(poses) > 0, 20.0)   # the first one runs
            spin_until(node, lambda: all(f.done() for f in futs), 60.0)
            out = [{'status': int(f.result().status),
                    'error_code': int(f.result().result.error_code),
                    'error_msg': f.result().result.error_msg} for f in futs]
            print('RESULT ' + json.dumps(out), flush=True)
            return 0
        for r in range(a.repeat):
            plan = make_plan(f'{a.task_id}-{r}', a.steps, a.points)
            if a.bad:
                plan.steps[1].first_point += 1
            if a.robot:
                from rcdpr.execution.plan_layout import robot_id
                from rcdpr.model import load_problem
                plan.robot_id = robot_id(load_problem(a.robot))
            if a.non_finite:
                plan.path_poses[2].position.y = float('nan')
            feedback = []
            state = {'cancel_sent': False, 'paused': None}
            poses.clear()
            stamps.clear()

            def on_fb(msg):
                f = msg.feedback
                feedback.append((int(f.step), int(f.path_index), int(f.state), time.monotonic()))

            gf = client.send_goal_async(ExecutePlan.Goal(plan=plan, rate=a.rate),
                                        feedback_callback=on_fb)
            spin_until(node, gf.done, 20.0)
            gh = gf.result()
            if not gh.accepted:
                out.append({'accepted': False})
                continue
            rf = gh.get_result_async()
            while not rf.done():
                rclpy.spin_once(node, timeout_sec=0.02)
                last = feedback[-1] if feedback else None
                if (a.cancel_at >= 0 and not state['cancel_sent'] and last
                        and last[1] >= a.cancel_at and last[2] == 2):
                    gh.cancel_goal_async()
                    state['cancel_sent'] = True
                    state['cancel_poses'] = len(poses)
                if (a.pause_at >= 0 and state['paused'] is None and last
                        and last[1] >= a.pause_at and last[2] == 2):
                    pause.wait_for_service(timeout_sec=5.0)
                    f1 = pause.call_async(SetBool.Request(data=True))
                    spin_until(node, f1.done, 5.0)
                    state['paused'] = time.monotonic()
                    state['poses_at_pause'] = len(poses)
                if (state['paused'] and not state.get('resumed')
                        and time.monotonic() - state['paused'] > a.pause_for):
                    state['poses_before_resume'] = len(poses)
                    f2 = pause.call_async(SetBool.Request(data=False))
                    spin_until(node, f2.done, 5.0)
                    state['resumed'] = time.monotonic()
            t_result = time.monotonic()
            res = rf.result()
            n_at_result = len(poses)
            spin_until(node, lambda: False, a.after)
            out.append({
                'accepted': True, 'status': int(res.status),
                'error_code': int(res.result.error_code), 'error_msg': res.result.error_msg,
                'steps_done': int(res.result.steps_done), 'last_point': int(res.result.last_point),
                'bag_path': res.result.bag_path, 'n_points': len(plan.path_poses),
                'run_time': res.result.run_time, 'motion_time': res.result.motion_time,
                'reconfiguration_time': res.result.reconfiguration_time,
                'setpoint_violations': int(res.result.setpoint_violations),
                'setpoint_report': res.result.setpoint_report, 'support_asked': list(asked),
                'poses': n_at_result, 'poses_after_result': len(poses) - n_at_result,
                'feedback_states': sorted({f[2] for f in feedback}),
                'max_path_index': max((f[1] for f in feedback), default=-1),
                'paused_at_poses': state.get('poses_at_pause'),
                'poses_before_resume': state.get('poses_before_resume'),
                'cancel_poses': state.get('cancel_poses'),
                'since_result': time.monotonic() - t_result,
                'pose_stamps': list(stamps),
                'marker_namespaces': sorted({m.ns for m in markers[-1].markers}) if markers
                else [],
                'marker_counts': {ns: sum(m.ns == ns for m in markers[-1].markers)
                                  for ns in {m.ns for m in markers[-1].markers}} if markers
                else {},
                'last_marker_text': next((m.text for m in markers[-1].markers
                                          if m.ns == 'configuration'), '') if markers
                else ''})
            print('TASK ' + json.dumps(out[-1]), flush=True)
        print('RESULT ' + json.dumps(out), flush=True)
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
