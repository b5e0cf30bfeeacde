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
"""The planner node's parameters (every one declared with its descriptor, resolved into
:class:`PlannerSettings`) and the cache key of a problem message.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

from rcdpr.app.requests import load_robot_description
from rcdpr.model import bundled_cases
from rcdpr.planning.verify import DEFAULT_REFINE
from rcdpr_ros import topics as T
from rcdpr_ros.maps import map_settings, METRICS_DESCRIPTION
from rcdpr_ros.parameters import declare, declare_memory_budget
from rclpy.serialization import serialize_message


@dataclass(frozen=True)
class PlannerSettings:
    """The read-only parameters of the planner node, resolved."""

    cache_dir: str
    data_dirs: list
    robot: dict
    feasibility_action: str
    fetch_map: bool
    server_timeout: float
    liveness_timeout: float
    frame_id: str
    max_maps: int
    map_settings: object
    verify_refine: int
    progress_log_period: float
    deadlines: dict               # {'selection_timeout': s or None, ...}


def declare_parameters(node) -> PlannerSettings:
    """Declare every planner parameter on ``node``; ProblemError naming a bad one."""
    cache_dir = declare(node, 'cache_dir', '', 'persistent map cache (empty = $RCDPR_CACHE '
                        'or ~/.cache/rcdpr/maps); may be shared with the feasibility node')
    data_dirs = [x for x in declare(
        node, 'data_dirs', [''], 'directories problem files named in requests may lie in',
        constraints='bundled cases are always allowed') if x]
    robot = load_robot_description(declare(
        node, 'robot_file', 'tubular-outer',
        'robot YAML (robot, layout, task) or bundled case for ROS-terms problems'))
    action = declare(node, 'feasibility_action', T.COMPUTE_FEASIBILITY_MAP,
                     'name of the ComputeFeasibilityMap action server')
    fetch_arrays = declare(node, 'fetch_map', True, 'ask for the map arrays in the action '
                           'result (nodes on different machines without a shared cache_dir)')
    declare(node, 'map_timeout', 600.0, 'default max wait for a feasibility map [s]',
            range=(0.1, 86400.0), read_only=False)
    server_timeout = declare(node, 'server_timeout', 10.0, 'max wait for the feasibility '
                             'action server to appear [s]', range=(0.0, 3600.0))
    liveness = declare(node, 'liveness_timeout', 3.0, 'the feasibility node counts as dead '
                       'when its heartbeat stops for this long [s]', range=(0.2, 600.0))
    frame_id = declare(node, 'frame_id', 'base', 'frame id of the plan poses (base frame F_b)')
    max_maps = declare(node, 'max_maps_in_memory', 4, 'feasibility maps kept in memory [-]',
                       range=(1, 1000))
    metrics = declare(node, 'metrics', '', METRICS_DESCRIPTION)
    declare(node, 'num_threads', 48, 'executor threads [-]: concurrent requests served '
            '(each waiting request holds one)', range=(2, 1024))
    refine = declare(node, 'verify_refine', DEFAULT_REFINE, 'samples per segment of the '
                     'verification between path points [-]', range=(1, 1000))
    declare(node, 'allow_violations', False, 'answer plans that violate a constraint '
            'between their path points (else error PLAN_VIOLATION)', read_only=False)
    declare_memory_budget(node, 'one stage of a request')
    log_period = declare(node, 'progress_log_period', 10.0, 'least time between two '
                         'progress lines of a stage (Step VII, planner, verification, '
                         'sequencing) in the log [s]; stages under 1 s log nothing',
                         range=(0.1, 3600.0))
    deadlines = {f'{name}_timeout': declare(node, f'{name}_timeout', 0.0, f'deadline of {what} '
                                            'per computation [s] (0 = none); past it the '
                                            'request gets TIMEOUT', range=(0.0, 86400.0)) or None
                 for name, what in (('selection', 'Step VII'), ('planner', 'the planner'),
                                    ('verify', 'the verification between path points'))}
    return PlannerSettings(
        cache_dir=cache_dir, data_dirs=data_dirs, robot=robot, feasibility_action=action,
        fetch_map=fetch_arrays, server_timeout=server_timeout, liveness_timeout=liveness,
        frame_id=frame_id, max_maps=max_maps, map_settings=map_settings(metrics),
        verify_refine=refine, progress_log_period=log_period, deadlines=deadlines)


def problem_digest(msg):
    """Cache key of a problem message: bundled cases by name, ROS terms by content, None for
    a YAML file (it may be edited: read every time).
    """
    if msg.case_name:
        return 'case:' + msg.case_name if msg.case_name in bundled_cases() else None
    return hashlib.sha256(serialize_message(msg)).hexdigest()
