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

"""ROS helpers shared by the rcdpr node packages (``rcdpr_feasibility``, ``rcdpr_planner``).

* :mod:`rcdpr_ros.parameters`: every node parameter declared with its descriptor;
* :mod:`rcdpr_ros.errors`: exception -> error code tables and the one-line ``error_msg``;
* :mod:`rcdpr_ros.topics`: the names and QoS of the executor's topics, services and actions;
* :mod:`rcdpr_ros.problems`, :mod:`rcdpr_ros.maps`: problem and feasibility-map messages.

Neither node package imports the other; both import this one.
"""
