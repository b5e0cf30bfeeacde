"""Test peer: serves rcdpr_msgs/srv/GetConfiguration and latches an ExitPointChange.

The answer is computed from the request alone (configuration `index` gets exit points
(index, cable, 0.5 * cable)), so the client can check it without sharing any state.
"""

import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from rcdpr_msgs.msg import Configuration, ExitPoint, ExitPointChange
from rcdpr_msgs.srv import GetConfiguration


class ConfigServer(Node):

    def __init__(self):
        super().__init__('config_server')
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.pub = self.create_publisher(ExitPointChange, 'rcdpr/exit_point_changes', latched)
        change = ExitPointChange(cable=3)
        change.from_position.x, change.to_position.x = 1.25, -1.5
        self.pub.publish(change)
        self.srv = self.create_service(GetConfiguration, 'rcdpr/get_configuration', self.on_request)

    def on_request(self, request, response):
        if request.index >= 1000:
            response.error_code = GetConfiguration.Response.INDEX_OUT_OF_RANGE
            response.error_msg = f'index {request.index} out of range [0, 1000)'
            return response
        cfg = Configuration(index=request.index, parameter_names=['u'],
                            parameter_values=[float(request.index)])
        for cable in range(8):
            ep = ExitPoint(cable=cable)
            ep.position.x, ep.position.y, ep.position.z = float(request.index), float(cable), 0.5 * cable
            cfg.exit_points.append(ep)
        response.configuration = cfg
        return response


def main():
    rclpy.init()
    node = ConfigServer()
    print('config_server ready', flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
