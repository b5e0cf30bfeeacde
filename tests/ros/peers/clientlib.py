"""Client-side helpers of the rcdpr node tests (used in the test process and by peer scripts).

``RosClient`` owns a private rclpy Context, one Node and a MultiThreadedExecutor spinning in a
background thread, so tests can call services and actions synchronously. Every wait has a
timeout; nothing sleeps a fixed time.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import rclpy
from rcdpr.planning.costs import REPORTED_COSTS
from rclpy.action import ActionClient
from rclpy.executors import MultiThreadedExecutor

from rcdpr_msgs.action import ComputeFeasibilityMap
from rcdpr_msgs.msg import ProblemDescription
from rcdpr_msgs.srv import PlanReconfiguration


class RosClient:
    def __init__(self, name="test_client", threads=4, namespace=""):
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node(name, namespace=namespace, context=self.ctx)
        self.executor = MultiThreadedExecutor(num_threads=threads, context=self.ctx)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()
        self.map_client = ActionClient(self.node, ComputeFeasibilityMap, "rcdpr/compute_feasibility_map")
        self.plan_client = self.node.create_client(PlanReconfiguration, "rcdpr/plan_reconfiguration")

    def close(self):
        self.executor.shutdown(timeout_sec=10.0)
        self.thread.join(10.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)

    # ------------------------------------------------------------------ futures
    @staticmethod
    def wait(future, timeout):
        done = threading.Event()
        future.add_done_callback(lambda _f: done.set())
        if not done.wait(timeout):
            raise TimeoutError(f"no answer within {timeout} s")
        return future.result()

    # ------------------------------------------------------------------ map action
    def send_map_goal(self, problem: ProblemDescription, feedback=None, return_map=False,
                      timeout=20.0, attempts=5):
        """Send a goal; retried when no answer comes (lost to a DDS matching race).

        After a server (re)start the first response can be lost before the server's response
        writer matched this client's reader (ros2/ros2#1253); a killed server's endpoints
        also linger until their lease expires. Each attempt waits ``timeout / attempts``.
        """
        assert self.map_client.wait_for_server(timeout_sec=timeout), "no map action server"
        goal = ComputeFeasibilityMap.Goal(problem=problem, return_map=return_map)
        cb = (lambda m: feedback.append((time.monotonic(), m.feedback))) if feedback is not None \
            else None
        for _ in range(attempts):
            try:
                handle = self.wait(self.map_client.send_goal_async(goal, feedback_callback=cb),
                                   timeout / attempts)
                break
            except TimeoutError:
                continue
        else:
            raise TimeoutError(f"goal not answered in {attempts} attempts")
        assert handle.accepted
        return handle

    def map_result(self, handle, timeout=120.0):
        res = self.wait(handle.get_result_async(), timeout)
        return res.status, res.result

    # ------------------------------------------------------------------ plan service
    def warm_up(self):
        """One cheap request, retried: completes Fast DDS's request/response matching.

        A fresh client's first response can be dropped when the server's response writer has
        not matched the client's reader yet (ros2/ros2#1253, ros2/rmw_fastrtps#418).
        """
        assert self.plan_client.wait_for_service(timeout_sec=20.0), "no plan service"
        for _ in range(20):
            fut = self.plan_client.call_async(PlanReconfiguration.Request(objective="warm-up",
                                                                          budget=-1))
            try:
                self.wait(fut, 3.0)
                return
            except TimeoutError:
                self.plan_client.remove_pending_request(fut)
        raise AssertionError("the plan service never answered")

    def plan(self, timeout=120.0, **fields):
        if not getattr(self, "_warm", False):
            self.warm_up()
            self._warm = True
        req = PlanReconfiguration.Request()
        req.h2 = float("nan")
        req.budget = -1
        for k, v in fields.items():
            setattr(req, k, v)
        return self.wait(self.plan_client.call_async(req), timeout)


def case(name: str) -> ProblemDescription:
    return ProblemDescription(case_name=name)


def small_problem(n_points=40, name="small", x=0.0) -> ProblemDescription:
    """A ROS-terms problem for the tubular-inner robot: a short open path, one sphere."""
    from geometry_msgs.msg import Point

    from rcdpr_msgs.msg import EnvironmentObject
    msg = ProblemDescription(name=name)
    msg.via_points = [Point(x=x, y=-1.0, z=1.0), Point(x=x, y=1.0, z=1.0),
                      Point(x=x + 0.3, y=1.0, z=1.4)]
    msg.segment_start, msg.segment_end = [0, 1], [1, 2]
    msg.start_via_point = 0
    msg.closed = ProblemDescription.CLOSED_OPEN
    msg.n_points = n_points
    msg.process_wrench_min = [-30.0, -30.0, 0.0, 0.0, 0.0, 0.0]
    msg.process_wrench_max = [30.0, 30.0, 0.0, 0.0, 0.0, 0.0]
    obj = EnvironmentObject(kind=EnvironmentObject.KIND_PRIMITIVE, name="ball")
    obj.primitive.type = obj.primitive.SPHERE
    obj.primitive.dimensions = [0.1]
    obj.pose.position.x, obj.pose.position.y, obj.pose.position.z = 1.5, 0.0, 0.3
    msg.environment = [obj]
    return msg


def plan_digest(plan) -> dict:
    """What two equal plans share: assignment, steps, costs (JSON-able)."""
    return {"assignment": [int(a) for a in plan.point_configuration],
            "steps": [[s.first_point, s.last_point, s.configuration.index, len(s.changes)]
                      for s in plan.steps],
            "costs": [float(getattr(plan, name)) for name, *_ in REPORTED_COSTS],
            "n_poses": len(plan.path_poses)}


def nan_equal(a, b) -> bool:
    return bool(np.array_equal(np.asarray(a, float), np.asarray(b, float), equal_nan=True))
