"""Test peer: a PlanReconfiguration server answering with a plan of exec_plans.py.

Stands in for the planner node so that the cell controller can be tested without a map.
A request with objective "bad" gets NO_PLAN (205).
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import rclpy  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rcdpr_msgs.srv import PlanReconfiguration  # noqa: E402

from exec_plans import make_plan  # noqa: E402


def main():
    rclpy.init()
    node = Node('fake_planner')

    def serve(req, resp):
        if req.objective == 'bad':
            resp.error_code = PlanReconfiguration.Response.NO_PLAN
            resp.error_msg = 'no combination of configurations covers the path (fake)'
            return resp
        resp.plan = make_plan(req.task_id, 3, 4)
        resp.planning_time.nanosec = 1000
        return resp

    node.create_service(PlanReconfiguration, 'rcdpr/plan_reconfiguration', serve)
    print('fake planner ready', flush=True)
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
