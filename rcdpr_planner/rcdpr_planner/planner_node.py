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
   or ROS terms + ``robot_description``);
2. a missing map is requested from the feasibility node's ``rcdpr/compute_feasibility_map`` action
   (:class:`rcdpr_planner.map_fetch.ActionMapFetch`), which may run on another machine: with ``fetch_map`` the
   arrays travel in the action result and are stored in ``cache_dir`` here;
3. the plan goes back as a ``ReconfigurationPlan``.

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
or the goal's answers (issue 14).

Admission (``rcdpr.admission``) compares every memory estimate with ``memory_budget``; Step
VII, the planner and the check each stop at their own deadline (``selection_timeout``,
``planner_timeout``, ``verify_timeout``; error TIMEOUT naming the stage).
"""

import hashlib
import sys
import threading
import time

from rcdpr.errors import RcdprError
from rcdpr.execution.plan_layout import robot_id
from rcdpr.mapping.store import default_root, MapStore
from rcdpr.model import bundled_cases
from rcdpr.app.planning import PlanningService
from rcdpr.planning.verify import DEFAULT_REFINE
from rcdpr.progress import log_reporter
from rcdpr.io.problem_request import load_robot_description, resolve_case
from rcdpr_feasibility import conversions as fconv
from rcdpr_feasibility.parameters import declare, declare_memory_budget
from rcdpr_msgs.action import ComputeFeasibilityMap
from rcdpr_msgs.srv import GetConfiguration, PlanReconfiguration
from rcdpr_planner import conversions as conv
from rcdpr_planner.map_fetch import ActionMapFetch, Heartbeat
import rclpy
from rclpy.action import ActionClient
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message

#: History depth of the service's request reader and response writer (concurrent clients).
SERVICE_QUEUE_DEPTH = 1000
#: Attempts per map fetch when the feasibility node does not answer a goal [-].
GOAL_ATTEMPTS = 3
#: Executor threads of the map client node (action client + heartbeat) [-]: the heartbeat is
#: read while goal responses and a large result are handled.
MAP_CLIENT_THREADS = 4


class PlannerNode(Node):
    """PlanReconfiguration and GetConfiguration services around a PlanningService."""

    def __init__(self, **kwargs):
        super().__init__('planner_node', **kwargs)
        cache_dir = declare(self, 'cache_dir', '', 'persistent map cache (empty = $RCDPR_CACHE '
                            'or ~/.cache/rcdpr/maps); may be shared with the feasibility node')
        self.data_dirs = [x for x in declare(
            self, 'data_dirs', [''], 'directories problem files named in requests may lie in',
            constraints='bundled cases are always allowed') if x]
        self.robot = load_robot_description(declare(
            self, 'robot_description', 'tubular-outer',
            'robot YAML (robot, layout, task) or bundled case for ROS-terms problems'))
        action = declare(self, 'feasibility_action', 'rcdpr/compute_feasibility_map',
                         'name of the ComputeFeasibilityMap action server')
        fetch_arrays = declare(self, 'fetch_map', True, 'ask for the map arrays in the action '
                               'result (nodes on different machines without a shared cache_dir)')
        declare(self, 'map_timeout', 600.0, 'default max wait for a feasibility map [s]',
                range=(0.1, 86400.0), read_only=False)
        server_timeout = declare(self, 'server_timeout', 10.0, 'max wait for the feasibility '
                                 'action server to appear [s]', range=(0.0, 3600.0))
        liveness = declare(self, 'liveness_timeout', 3.0, 'the feasibility node counts as dead '
                           'when its heartbeat stops for this long [s]', range=(0.2, 600.0))
        self.frame_id = declare(self, 'frame_id', 'base',
                                'frame id of the plan poses (base frame F_b)')
        max_maps = declare(self, 'max_maps_in_memory', 4, 'feasibility maps kept in memory [-]',
                           range=(1, 1000))
        metrics = declare(self, 'metrics', '', fconv.METRICS_DESCRIPTION)
        declare(self, 'num_threads', 48, 'executor threads [-]: concurrent requests served '
                '(each waiting request holds one)', range=(2, 1024))
        refine = declare(self, 'verify_refine', DEFAULT_REFINE, 'samples per segment of the '
                         'verification between path points [-]', range=(1, 1000))
        declare(self, 'allow_violations', False, 'answer plans that violate a constraint '
                'between their path points (else error PLAN_VIOLATION)', read_only=False)
        declare_memory_budget(self, 'one stage of a request')
        log_period = declare(self, 'progress_log_period', 10.0, 'least time between two '
                             'progress lines of a stage (Step VII, planner, verification, '
                             'sequencing) in the log [s]; stages under 1 s log nothing',
                             range=(0.1, 3600.0))
        progress = log_reporter(self.get_logger().info, log_period)
        deadlines = {name: declare(self, f'{name}_timeout', 0.0, f'deadline of {what} per '
                                   'computation [s] (0 = none); past it the request gets TIMEOUT',
                                   range=(0.0, 86400.0)) or None
                     for name, what in (('selection', 'Step VII'), ('planner', 'the planner'),
                                        ('verify', 'the verification between path points'))}

        self.store = MapStore(cache_dir or default_root())
        mset = fconv.map_settings(metrics)
        group = ReentrantCallbackGroup()
        action = self.resolve_topic_name(action, only_expand=True)   # as the action client
        self._map_node = rclpy.create_node(
            f'{self.get_name()}_map_client', namespace=self.get_namespace(),
            context=self.context, use_global_arguments=False, start_parameter_services=False)
        self.fetch_map = ActionMapFetch(self, ActionClient(
            self._map_node, ComputeFeasibilityMap, action,
            callback_group=ReentrantCallbackGroup()), self.store, fetch_arrays)
        # its own group and thread: a long result callback (a map of 168 MB) cannot delay it
        self.heartbeat = Heartbeat(self._map_node, f'{action}/heartbeat', liveness,
                                   MutuallyExclusiveCallbackGroup())
        self._map_executor = MultiThreadedExecutor(num_threads=MAP_CLIENT_THREADS,
                                                   context=self.context)
        self._map_executor.add_node(self._map_node)
        threading.Thread(target=_spin, args=(self._map_executor,), name='map-client',
                         daemon=True).start()
        self.service = PlanningService(
            self.fetch_map, store=self.store, map_settings=mset, max_maps=max_maps,
            fetch_attempts=GOAL_ATTEMPTS, log=self.get_logger().warn,
            verify_refine=refine, progress=progress,
            alive=self.heartbeat.alive, source_timeout=server_timeout,
            **{f'{name}_timeout': t for name, t in deadlines.items()})
        self._lock = threading.Lock()
        self._robot_configs = None
        # One response writer serves every client: with the default depth of 10 a burst of
        # answers (all requests waiting for one map are released together) overwrites unacked
        # responses, and a burst of requests overflows the request reader. Keep up to 1000.
        qos = QoSProfile(depth=SERVICE_QUEUE_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
        self._srv = self.create_service(PlanReconfiguration, 'rcdpr/plan_reconfiguration',
                                        self.on_request, qos_profile=qos, callback_group=group)
        self._cfg_srv = self.create_service(GetConfiguration, 'rcdpr/get_configuration',
                                            self.on_get_configuration, callback_group=group)
        self.get_logger().info(f'map cache {self.store.root}, data dirs {self.data_dirs}')

    # ------------------------------------------------------------------ services
    def on_request(self, request, response):
        """Answer one PlanReconfiguration request; a failure becomes an error code."""
        t0 = time.perf_counter()
        try:
            settings = conv.settings_from_request(request)
            timeout = conv.duration_from_msg(request.timeout) or \
                self.get_parameter('map_timeout').value
            served = self.service.serve(
                settings, map_id=request.map_id, digest=self._digest(request.problem),
                build=lambda: fconv.problem_from_msg(request.problem, self.robot,
                                                     self.data_dirs),
                source=request.problem, timeout=timeout, allow_violations=request.allow_violations
                or self.get_parameter('allow_violations').value)
            self.get_logger().info(served.check.format().splitlines()[0])
            k = served.known
            response.plan = conv.plan_to_msg(
                served.plan, k.problem.configurations(), k.path.positions, k.path.rotations,
                task_id=request.task_id, map_id=k.key, robot_id=robot_id(k.problem),
                frame_id=self.frame_id,
                stamp=self.get_clock().now().to_msg())
            response.map_from_cache = served.map_from_cache
        except Exception as exc:  # noqa: B902 -- every failure is answered; the node keeps serving
            self._refuse(response, exc)
        response.planning_time = conv.duration_to_msg(time.perf_counter() - t0)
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
        response.error_msg = conv.error_message_of(exc)
        if response.error_code == response.UNKNOWN:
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
        """End every wait (PlanningService.close), stop the map client's executor."""
        self.service.close()
        self._map_executor.shutdown(timeout_sec=1.0)
        self._map_node.destroy_node()

    @staticmethod
    def _digest(msg):
        """Cache key of a problem message: bundled cases by name, ROS terms by content."""
        if msg.case_name:  # a YAML file may be edited: read every time
            return 'case:' + msg.case_name if msg.case_name in bundled_cases() else None
        return hashlib.sha256(serialize_message(msg)).hexdigest()


def _spin(executor):
    try:
        executor.spin()
    except ExternalShutdownException:
        pass


def main(args=None):
    rclpy.init(args=args)
    node = executor = None
    try:
        node = PlannerNode()
        executor = MultiThreadedExecutor(num_threads=node.get_parameter('num_threads').value)
        executor.add_node(node)
        print('planner_node ready', flush=True)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RcdprError as exc:
        print(f'planner_node: error: {exc}', file=sys.stderr, flush=True)
        return 2
    finally:
        if node is not None:
            node.service.close()                 # every waiting request ends now (SIGINT)
        if executor is not None:
            executor.shutdown(timeout_sec=1.0)
        if node is not None:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
