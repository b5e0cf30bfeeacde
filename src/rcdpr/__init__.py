"""rcdpr: discrete reconfiguration planning for reconfigurable cable-driven parallel robots.

The method is Gagliardini, Caro, Gouttefarde, Girin, "Discrete reconfiguration planning for
cable-driven parallel robots", Mechanism and Machine Theory 100 (2016) 313-337. Equation
numbers in docstrings refer to that paper.

This package is the ROS-free core: it never imports rclpy or any ``*_msgs`` package.
"""

__version__ = "0.1.0"
