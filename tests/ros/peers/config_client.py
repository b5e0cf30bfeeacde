"""Test peer: receives the latched ExitPointChange, calls GetConfiguration, prints JSON."""

import json
import sys
import time

import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from rcdpr_msgs.msg import ExitPointChange
from rcdpr_msgs.srv import GetConfiguration


def main():
    rclpy.init()
    node = Node('config_client')
    received = []
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node.create_subscription(ExitPointChange, 'rcdpr/exit_point_changes', received.append, latched)
    client = node.create_client(GetConfiguration, 'rcdpr/get_configuration')
    result = {}
    try:
        if not client.wait_for_service(timeout_sec=20.0):
            print(json.dumps({'error': 'service not available'}), flush=True)
            return 1
        for index in (7, 5000):
            future = client.call_async(GetConfiguration.Request(case_name='test', index=index))
            rclpy.spin_until_future_complete(node, future, timeout_sec=10.0)
            resp = future.result()
            result[str(index)] = {
                'error_code': resp.error_code, 'error_msg': resp.error_msg,
                'exit_points': [[p.position.x, p.position.y, p.position.z]
                                for p in resp.configuration.exit_points]}
        deadline = time.monotonic() + 10.0
        while not received and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        result['changes'] = [{'cable': m.cable, 'from_x': m.from_position.x, 'to_x': m.to_position.x}
                             for m in received]
        print('RESULT ' + json.dumps(result), flush=True)
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
