"""The 12-cable user cell (examples/cells/cell12) end to end without ROS: a plan with two
reconfigurations run by the executor's session (rcdpr.app.execution) through a port that writes
a rosbag2 bag, read back with stock rosbags only (scripts/check_bag_continuity.py): between any
two consecutive cable set-points the change is at most v_max x 2 ticks + 1 mm (before the
pulley-move ramps: 1.47 m in one tick on such a cell), and the platform does not move while a
pulley travels.

The plan is laid out by hand over configurations 49, 21 and 0, which balance the weight on the
path between their points (min-norm tensions at every sample): the continuity concerns the motion, not
the planner. The sequencing's search is given 0.5 s a level here (its bound in time).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from rcdpr.app import execution as X
from rcdpr.execution import bag as B
from rcdpr.execution import motion as M
from rcdpr.execution import plan_layout as PL
from rcdpr.execution import sequencing as S
from rcdpr.model import load_problem

from portutil import SimClock

ROOT = Path(__file__).resolve().parent.parent
CELL = ROOT / "examples" / "cells" / "cell12" / "cell12.yaml"
CONFIGS = (49, 21, 0)
RATE = 100.0         # Hz, the demo's


class BagPort(SimClock):
    """An ExecutionPort that serializes what the executor publishes into a bag (rosbags types,
    the recorder of the executor) with a simulated clock; every request is acknowledged."""

    ack_topic = B.TOPIC_ACK

    def __init__(self, recorder, m):
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore

        self.ts = get_typestore(Stores.ROS2_JAZZY)
        types = {}
        for f in sorted((ROOT / "rcdpr_msgs" / "msg").glob("*.msg")):
            types.update(get_types_from_msg(f.read_text(), f"rcdpr_msgs/msg/{f.stem}"))
        self.ts.register(types)
        super().__init__(1000.0)
        self.rec, self.m = recorder, m
        self.names = [f"cable_{i}" for i in range(m)]

    def _w(self, topic, typename, stamp_ns, **fields):
        cls = self.ts.types[typename]
        msg = cls(**fields)
        self.rec.write(topic, stamp_ns, bytes(self.ts.serialize_cdr(msg, typename)))

    def _header(self, ns):
        T = self.ts.types
        return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
            sec=ns // 10**9, nanosec=ns % 10**9), frame_id="base")

    def cancel_requested(self):
        return False

    def paused(self):
        return False

    def publish_plan(self, stamp_ns):
        pass

    def request_change(self, step, change, stamp_ns):
        T = self.ts.types
        P = T["geometry_msgs/msg/Point"]

        def pt(a):
            return P(x=float(a[0]), y=float(a[1]), z=float(a[2]))

        mv = None if change is None else change.move
        conf = T["rcdpr_msgs/msg/Configuration"](
            index=CONFIGS[step], parameter_names=[], parameter_values=np.zeros(0),
            exit_points=[] if change is None else [
                T["rcdpr_msgs/msg/ExitPoint"](cable=i, position=pt(change.exit_points[i]))
                for i in range(self.m)])
        self._w(B.TOPIC_REQUEST, "rcdpr_msgs/msg/ExitPointMove", stamp_ns,
                header=self._header(stamp_ns), task_id="cell12", step=step,
                position=0xFFFFFFFF if change is None else 0, n_moves=0,
                cable=255 if change is None else change.cable,
                from_position=pt(np.zeros(3) if change is None else change.before),
                to_position=pt(np.zeros(3) if change is None else change.after),
                length_before=0.0 if mv is None else mv.length_before,
                length_payout=0.0 if mv is None else mv.length_payout,
                length_after=0.0 if mv is None else mv.length_after,
                expected_duration=T["builtin_interfaces/msg/Duration"](sec=0, nanosec=0),
                platform_supported=bool(change is not None and change.supported),
                configuration=conf)
        self.pending = (step, 255 if change is None else change.cable,
                        0.0 if mv is None else mv.travel_time)

    def wait_ack(self, step, cable, timeout):
        self.t += self.pending[2]                     # the pulley travels
        ns = self.now_ns()
        self._w(B.TOPIC_ACK, "rcdpr_msgs/msg/ReconfigurationAck", ns, header=self._header(ns),
                task_id="cell12", step=step, cable=255 if cable == X.WHOLE_STEP else cable,
                success=True, message="")
        return X.Ack(True)

    def request_support(self, step, where):
        self.asked = where

    def wait_support(self, step, timeout):
        return X.Ack(True)

    def publish_trajectory(self, stamp_ns, start_ns, times, q, v, a):
        pass

    def publish_setpoint(self, stamp_ns, position, quaternion, q, v, tension):
        T = self.ts.types
        h = self._header(stamp_ns)
        pose = T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=float(position[0]), y=float(position[1]),
                                                  z=float(position[2])),
            orientation=T["geometry_msgs/msg/Quaternion"](x=float(quaternion[0]),
                                                          y=float(quaternion[1]),
                                                          z=float(quaternion[2]),
                                                          w=float(quaternion[3])))
        self._w(B.TOPIC_POSE, "geometry_msgs/msg/PoseStamped", stamp_ns, header=h, pose=pose)
        self._w(B.TOPIC_JOINTS, "sensor_msgs/msg/JointState", stamp_ns, header=h,
                name=self.names, position=np.asarray(q, float), velocity=np.asarray(v, float),
                effort=np.asarray(tension, float))

    def publish_markers(self, *args):
        pass

    def feedback(self, step, path_index, state):
        pass

    def flush(self):
        self.rec.flush()

    def log(self, level, text):
        pass


@pytest.fixture(scope="module")
def cell12_bag(tmp_path_factory):
    mp = pytest.MonkeyPatch()
    mp.setattr(S, "DEFAULT_MAX_SECONDS", 0.5)
    try:
        problem = load_problem(CELL)
        path = problem.discretized_path()
        n, m = path.n_points, problem.robot.n_cables
        ep = problem.configurations().exit_points(list(CONFIGS))
        cut = [0, n // 3, 2 * n // 3, n]
        steps = [(cut[k], cut[k + 1] - 1, list(range(m)), ep[k]) for k in range(3)]
        lay = PL.layout_plan(path.positions, np.tile([0.0, 0, 0, 1], (n, 1)), steps, n, m)
        limits = M.MotionLimits.from_problem(problem)
        task = X.prepare_task(problem, PL.robot_id(problem), lay, CONFIGS, limits, 1 / RATE)
    finally:
        mp.undo()
    bag = tmp_path_factory.mktemp("cell12") / "bag"
    rec = B.BagRecorder(bag, custom_data=limits.custom_data("length"))
    X.ExecutionSession(task, BagPort(rec, m)).run()
    rec.close("succeeded")
    return task, bag


def test_cell12_set_points_are_continuous_read_with_stock_rosbags(cell12_bag):
    sys.path.insert(0, str(ROOT / "scripts"))
    from check_bag_continuity import read

    task, bag = cell12_bag
    res = read(bag)
    moves = [mv for r in task.reconfigurations if r is not None for mv in r.moves]
    assert len(moves) >= 12 and len(res["moves"]) == len(moves)
    v = task.motion.limits.cable_speed
    assert res["tick_s"] == pytest.approx(1 / RATE, abs=1e-9)
    assert res["bound_m"] == pytest.approx(v * 2 / RATE + 1e-3)
    assert res["continuous"] and res["max_step_m"] <= v / RATE + 1e-9, res["max_step_m"]
    # the platform rests while every pulley travels
    assert max(mv["platform_moved_during_travel_m"] for mv in res["moves"]) == 0.0
    # what the stream would have been without the ramps: the jump at each reconfiguration
    jumps = [np.abs(task.setpoints[k].samples.length[0]
                    - task.setpoints[k - 1].samples.length[-1]).max() for k in (1, 2)]
    assert max(jumps) > 0.5
