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

"""Planner node: serves ``rcdpr_msgs/srv/PlanReconfiguration`` (paper §3.7-3.10).

A translator around :class:`rcdpr.app.planning.PlanningService`, which holds the caches,
shares one map fetch among concurrent requests for the same map, retries and plans:

1. the request becomes :class:`rcdpr.planning.settings.PlanSettings` (empty fields: its
   defaults, as the ``.srv`` states) and a problem (bundled case, YAML inside ``data_dirs``,
   or ROS terms + ``robot_file``);
2. a missing map is requested from the feasibility node's ``rcdpr/compute_feasibility_map`` action
   (:class:`rcdpr_planner.map_fetch.ActionMapFetch`), which may run on another machine: with ``fetch_map`` the
   arrays travel in the action result and are stored in ``cache_dir`` here;
3. the plan goes back as a ``ReconfigurationPlan``; a checked plan without a violation is also
   kept in ``cache_dir/plans`` (:mod:`rcdpr.app.plan_cache`, as ``rcdpr plan`` keeps it), so a
   restarted node answers a repeat request without the map.

The feasibility node's liveness is its heartbeat (``<feasibility_action>/heartbeat``: the
action name expanded in this node's namespace, as the action client expands it, plus
``/heartbeat``; the feasibility node derives its topic from its ``action_name`` the same
way): when it stops for ``liveness_timeout``, the service fails every request waiting for a
map at once (FEASIBILITY_UNAVAILABLE); the next request sends the goal again. Every failure
is answered with the error code of :func:`rcdpr_planner.conversions.error_code_of` and a
message; the node keeps serving. Service callbacks run in a ``ReentrantCallbackGroup`` on a
``MultiThreadedExecutor`` (``num_threads``), so many clients are served while a map is
computed. Each waiting request holds one of those threads, so the action client and the
heartbeat subscription live on a small node of their own (``<name>_map_client``) spun by its
own executor thread: more waiting requests than ``num_threads`` cannot starve the heartbeat
or the goal's answers.

Admission (``rcdpr.admission``) compares every memory estimate with ``memory_budget``; Step
VII, the planner and the check each stop at their own deadline (``selection_timeout``,
``planner_timeout``, ``verify_timeout``; error TIMEOUT naming the stage).
"""

import sys
import threading
import time

from rcdpr.app.plan_cache import PlanCache
from rcdpr.app.planning import PlanningService
from rcdpr.planning.coverage import NoPlanError
from rcdpr.execution.plan_layout import robot_id
from rcdpr.app.requests import resolve_case
from rcdpr.mapping.store import default_root, MapStore
from rcdpr.progress import log_reporter
from rcdpr_msgs.srv import GetConfiguration, PlanReconfiguration
from rcdpr_planner import conversions as conv
from rcdpr_planner.map_fetch import MapClient
from rcdpr_planner.planner_io import declare_parameters, problem_digest
from rcdpr_ros import errors, topics as T
from rcdpr_ros.node import serve
from rcdpr_ros.problems import duration_from_msg, duration_to_msg, problem_from_msg
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node

#: Attempts per map fetch when the feasibility node does not answer a goal [-].
GOAL_ATTEMPTS = 3


class PlannerNode(Node):
    """PlanReconfiguration and GetConfiguration services around a PlanningService."""

    def __init__(self, **kwargs):
        super().__init__('planner_node', **kwargs)
        cfg = declare_parameters(self)
        self.data_dirs, self.robot, self.frame_id = cfg.data_dirs, cfg.robot, cfg.frame_id
        self.store = MapStore(cfg.cache_dir or default_root())
        self.maps = MapClient(self, cfg.feasibility_action, self.store, cfg.fetch_map,
                              cfg.liveness_timeout)
        self.service = PlanningService(
            self.maps.fetch, store=self.store, plan_cache=PlanCache(self.store.root),
            map_settings=cfg.map_settings,
            max_maps=cfg.max_maps, fetch_attempts=GOAL_ATTEMPTS, log=self.get_logger().warn,
            verify_refine=cfg.verify_refine,
            progress=log_reporter(self.get_logger().info, cfg.progress_log_period),
            alive=self.maps.heartbeat.alive, source_timeout=cfg.server_timeout,
            **cfg.deadlines)
        self._lock = threading.Lock()
        self._robot_configs = None
        group = ReentrantCallbackGroup()
        # a deep queue: bursts of requests and of answers (topics.PLANNING_SERVICE)
        self._srv = self.create_service(PlanReconfiguration, T.PLAN_RECONFIGURATION,
                                        self.on_request, qos_profile=T.PLANNING_SERVICE,
                                        callback_group=group)
        self._cfg_srv = self.create_service(GetConfiguration, T.GET_CONFIGURATION,
                                            self.on_get_configuration, callback_group=group)
        self.get_logger().info(f'map cache {self.store.root}, data dirs {self.data_dirs}')

    def on_request(self, request, response):
        """Answer one PlanReconfiguration request; a failure becomes an error code."""
        t0 = time.perf_counter()
        try:
            settings = conv.settings_from_request(request)
            timeout = duration_from_msg(request.timeout) or \
                self.get_parameter('map_timeout').value
            served = self.service.serve(
                settings, map_id=request.map_id, digest=problem_digest(request.problem),
                build=lambda: problem_from_msg(request.problem, self.robot, self.data_dirs),
                source=request.problem, timeout=timeout, allow_violations=request.allow_violations
                or self.get_parameter('allow_violations').value)
            self.get_logger().info(served.check.format().splitlines()[0])
            k = served.known
            response.plan = conv.plan_to_msg(
                served.plan, k.problem.configurations(), k.path.positions, k.path.rotations,
                task_id=request.task_id, map_id=k.key, robot_id=robot_id(k.problem),
                frame_id=self.frame_id, stamp=self.get_clock().now().to_msg())
            response.map_from_cache = served.map_from_cache
        except Exception as exc:  # noqa: B902 -- every failure is answered; the node keeps serving
            self._refuse(response, exc)
        response.planning_time = duration_to_msg(time.perf_counter() - t0)
        return response

    def on_get_configuration(self, request, response):
        """Configuration ``index`` of a case (empty case name: the robot description)."""
        try:
            configs = resolve_case(request.case_name, self.data_dirs).configurations() \
                if request.case_name else self._robot_configurations()
            if request.index < configs.n_configs:
                response.configuration = conv.configuration_to_msg(configs, request.index)
            else:
                response.error_code = response.INDEX_OUT_OF_RANGE
                response.error_msg = f'index {request.index} out of range [0, ' \
                                     f'{configs.n_configs})'
        except Exception as exc:  # noqa: B902 -- the node keeps serving
            self._refuse(response, exc)
        return response

    def _refuse(self, response, exc):
        response.error_code = conv.error_code_of(exc, type(response))
        response.error_msg = errors.error_message_of(exc)
        if isinstance(exc, NoPlanError) and hasattr(response, 'no_plan'):
            conv.no_plan_to_msg(exc.diagnosis, response.no_plan)   # the cause as fields
        if errors.is_internal(exc):
            self.get_logger().error(f'request failed: {exc!r}')
        self.get_logger().warn(f'request refused ({response.error_code}): '
                               f'{response.error_msg}', throttle_duration_sec=1.0)

    def _robot_configurations(self):
        from rcdpr.model import ConfigurationSet, Layout
        with self._lock:
            if self._robot_configs is None:
                self._robot_configs = ConfigurationSet(Layout.model_validate(self.robot['layout']))
            return self._robot_configs

    def close(self):
        """End every wait (PlanningService.close), stop the map client."""
        self.service.close()
        self.maps.close()


def main(args=None):
    # stop: every waiting request ends at once (SIGINT), so the executor's threads can join
    return serve(PlannerNode, 'planner_node', threads=lambda n: n.get_parameter('num_threads').value,
                 stop=lambda n: n.service.close(), finish=PlannerNode.close, args=args)


if __name__ == '__main__':
    sys.exit(main())
