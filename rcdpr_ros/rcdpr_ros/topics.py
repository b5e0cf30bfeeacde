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

"""Names and QoS of the topics, services and actions of the cell (docs/executor.md, docs/ros.md).

Relative names (they resolve in the node's namespace). Every node, the simulated drivers and the
cell controller use these, so a name or a QoS is written once (tests/test_architecture.py finds
any other); the bag's topic names and recorded QoS (rcdpr.execution.bag, no ROS import) are
checked against them (tests/ros/test_topics.py).
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

PLAN = 'rcdpr/plan'                                  # ReconfigurationPlan of the running task
EXIT_POINT_CHANGES = 'rcdpr/exit_point_changes'      # ReconfigurationPlan, one change each
RECONFIGURATION_DONE = 'rcdpr/reconfiguration_done'  # ReconfigurationAck per change
PLATFORM_POSE = 'rcdpr/platform_pose'                # PoseStamped set-points
CABLE_STATES = 'rcdpr/cable_states'                  # JointState set-points
CABLE_TRAJECTORY = 'rcdpr/cable_trajectory'          # JointTrajectory per step (default)
MARKERS = 'rcdpr/markers'                            # MarkerArray for RViz
PAUSE = 'rcdpr/pause'                                # std_srvs/SetBool
EXECUTE_PLAN = 'rcdpr/execute_plan'                  # ExecutePlan action
PLAN_RECONFIGURATION = 'rcdpr/plan_reconfiguration'  # PlanReconfiguration service
GET_CONFIGURATION = 'rcdpr/get_configuration'        # GetConfiguration service
COMPUTE_FEASIBILITY_MAP = 'rcdpr/compute_feasibility_map'  # ComputeFeasibilityMap action
SETPOINT_VIOLATIONS = 'rcdpr/setpoint_violations'    # DiagnosticStatus from the winch drivers
CONFIRM_SUPPORT = 'rcdpr/confirm_support'            # std_srvs/Trigger of the cell controller


def heartbeat(action: str) -> str:
    """The heartbeat topic (``builtin_interfaces/Time``) of the feasibility node serving
    ``action`` (its name as expanded in the node's namespace).
    """
    return f'{action}/heartbeat'


#: The last message stays for a late subscriber (plan, change requests, trajectory, markers).
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
#: The set-point stream (poses, cable states).
COMMANDS = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
#: The acknowledgements of the pulley controllers.
ACKS = QoSProfile(depth=20, reliability=ReliabilityPolicy.RELIABLE,
                  durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
#: The winch drivers' side of the set-point stream (poses, cable states, trajectories) and their
#: violation reports: a deeper queue than COMMANDS, so a checker busy for a moment drops nothing.
CHECKS = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
#: The heartbeat: only the newest beat matters.
HEARTBEAT = QoSProfile(depth=1)
#: The planner's service. One response writer serves every client: with the default depth of 10
#: a burst of answers (all requests waiting for one map are released together) overwrites
#: unacked responses, and a burst of requests overflows the request reader. Keep up to 1000.
PLANNING_SERVICE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
