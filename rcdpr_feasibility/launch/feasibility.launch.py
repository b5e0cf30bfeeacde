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

"""Start the feasibility node alone (e.g. on a compute machine).

    ros2 launch rcdpr_feasibility feasibility.launch.py [params:=/path/feasibility.yaml]
                                                        [namespace:=cell1]

Its names are relative (``rcdpr/compute_feasibility_map``); ``namespace`` prefixes them. The
packaged file's section ``/**/feasibility_node`` matches the node in any namespace.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare


def generate_launch_description():
    default_params = PathJoinSubstitution(
        [FindPackageShare('rcdpr_feasibility'), 'config', 'feasibility.yaml'])
    return LaunchDescription([
        DeclareLaunchArgument('params', default_value=default_params,
                              description='parameter YAML (feasibility_node section)'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='ROS namespace of the node'),
        Node(package='rcdpr_feasibility', executable='feasibility_node',
             name='feasibility_node', namespace=LaunchConfiguration('namespace'),
             parameters=[LaunchConfiguration('params')], output='screen'),
    ])
