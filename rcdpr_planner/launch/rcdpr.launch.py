# Copyright 2026 rcdpr developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""Bring up the feasibility node, the planner node and (optionally) the executor and drivers.

    ros2 launch rcdpr_planner rcdpr.launch.py
    ros2 launch rcdpr_planner rcdpr.launch.py robot:=/cells/my.yaml with_drivers:=true
    ros2 launch rcdpr_planner rcdpr.launch.py params:=/path/rcdpr.yaml with_executor:=true
    ros2 launch rcdpr_planner rcdpr.launch.py namespace:=cell1 with_drivers:=true

All nodes read their parameters from one YAML (default: this package's config/rcdpr.yaml),
the same file ``rcdpr bringup --params`` uses in the pip environment. Every name is relative
(``rcdpr/plan_reconfiguration``, ...): ``namespace:=cell1`` moves them to ``/cell1/rcdpr/...``.
The file's sections must then match namespaced nodes: the packaged file writes them
``/**/NAME`` (``rcdpr bringup`` rewrites plain ``NAME`` sections itself; launch cannot).
``with_drivers`` starts the simulated pulley and winch drivers, and the executor they serve.
``robot:=CELL.yaml`` puts every node on that robot as ``rcdpr bringup --robot`` does (the
parameter ``robot_file`` of each node, the file's directory added to ``data_dirs``; one
definition: ``rcdpr_planner.bringup.robot_parameters``), on top of the parameter file.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution, PythonExpression
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare


def generate_launch_description():
    params = LaunchConfiguration('params')
    namespace = LaunchConfiguration('namespace')
    drivers = LaunchConfiguration('with_drivers')
    executor = PythonExpression(["'", LaunchConfiguration('with_executor'), "'.lower() == 'true'"
                                 " or '", drivers, "'.lower() == 'true'"])
    default_params = PathJoinSubstitution(
        [FindPackageShare('rcdpr_planner'), 'config', 'rcdpr.yaml'])

    def nodes(context):
        from rcdpr_planner.bringup import read_params, robot_parameters

        robot = LaunchConfiguration('robot').perform(context).strip()
        over = robot_parameters(robot, read_params(params.perform(context))) if robot else {}

        def node(package, executable, name, condition=None):
            return Node(package=package, executable=executable, name=name,
                        namespace=namespace, parameters=[params, *([over[name]] if name in over else [])],
                        output='screen', condition=condition)

        return [
            node('rcdpr_feasibility', 'feasibility_node', 'feasibility_node',
                 IfCondition(LaunchConfiguration('with_feasibility'))),
            node('rcdpr_planner', 'planner_node', 'planner_node'),
            node('rcdpr_planner', 'executor_node', 'rcdpr_executor', IfCondition(executor)),
            node('rcdpr_planner', 'sim_pulley_driver', 'rcdpr_sim_pulley_driver',
                 IfCondition(drivers)),
            node('rcdpr_planner', 'sim_winch_driver', 'rcdpr_sim_winch_driver',
                 IfCondition(drivers)),
        ]

    return LaunchDescription([
        DeclareLaunchArgument('params', default_value=default_params,
                              description='parameter YAML of all rcdpr nodes'),
        DeclareLaunchArgument('robot', default_value='',
                              description='the robot of every node (robot_file): problem YAML '
                                          'or bundled case; its directory joins data_dirs '
                                          '(default: the parameter file\'s robot_file)'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='ROS namespace of every node (names '
                                          '<namespace>/rcdpr/...)'),
        DeclareLaunchArgument('with_executor', default_value='false',
                              description='also start the executor node'),
        DeclareLaunchArgument('with_drivers', default_value='false',
                              description='also start the simulated pulley and winch drivers '
                                          '(and the executor)'),
        DeclareLaunchArgument('with_feasibility', default_value='true',
                              description='start the feasibility node here (false: it runs '
                                          'on another machine)'),
        OpaqueFunction(function=nodes),
    ])
