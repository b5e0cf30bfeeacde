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

"""Bring up the feasibility node, the planner node and (optionally) the executor.

    ros2 launch rcdpr_planner rcdpr.launch.py
    ros2 launch rcdpr_planner rcdpr.launch.py params:=/path/rcdpr.yaml with_executor:=true

All nodes read their parameters from one YAML (default: this package's config/rcdpr.yaml),
the same file ``rcdpr bringup --params`` uses in the pip environment.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare


def generate_launch_description():
    params = LaunchConfiguration('params')
    default_params = PathJoinSubstitution(
        [FindPackageShare('rcdpr_planner'), 'config', 'rcdpr.yaml'])
    return LaunchDescription([
        DeclareLaunchArgument('params', default_value=default_params,
                              description='parameter YAML of all rcdpr nodes'),
        DeclareLaunchArgument('with_executor', default_value='false',
                              description='also start the executor node'),
        DeclareLaunchArgument('with_feasibility', default_value='true',
                              description='start the feasibility node here (false: it runs '
                                          'on another machine)'),
        Node(package='rcdpr_feasibility', executable='feasibility_node',
             name='feasibility_node', parameters=[params], output='screen',
             condition=IfCondition(LaunchConfiguration('with_feasibility'))),
        Node(package='rcdpr_planner', executable='planner_node', name='planner_node',
             parameters=[params], output='screen'),
        Node(package='rcdpr_planner', executable='executor_node', name='rcdpr_executor',
             parameters=[params], output='screen',
             condition=IfCondition(LaunchConfiguration('with_executor'))),
    ])
