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

A thin adapter around :func:`rcdpr.planning.plan`:

1. the request is validated (objective, planner, h1, h2, budget) and its problem built
   (bundled case, YAML inside ``data_dirs``, or ROS terms + ``robot_description``);
2. the feasibility map is taken from memory, else from the persistent cache ``cache_dir``, else
   requested from the feasibility node's ``compute_feasibility_map`` action -- which may run on
   another machine: with ``fetch_map`` the arrays travel in the action result and are stored
   here. Concurrent requests for one missing map share one goal;
3. the plan is computed (and memoized per map and arguments) and returned as a
   ``ReconfigurationPlan``.

Every failure is answered with an error code and message; the node keeps serving. Callbacks run
in a ``ReentrantCallbackGroup`` on a ``MultiThreadedExecutor`` (``num_threads``), so many clients
are served concurrently while a map is being computed.
"""

import collections
import hashlib
import math
import sys
import threading
import time

from rcdpr.planning import costs
from rcdpr.errors import (MapStoreError, PlanningError, ProblemError, RcdprError,
                          UnknownCaseError)
from rcdpr.mapping.engine import resolve_path
from rcdpr.model import bundled_cases
from rcdpr.planning import plan as core_plan
from rcdpr.io.problem_request import FileNotAllowedError, load_robot_description, resolve_case
from rcdpr.mapping.store import default_root, map_key, MapStore
from rcdpr_feasibility import conversions as fconv
from rcdpr_msgs.action import ComputeFeasibilityMap
from rcdpr_msgs.srv import GetConfiguration, PlanReconfiguration
from rcdpr_planner import conversions as conv
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import ParameterType
import rclpy
from rclpy.action import ActionClient
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message

Response = PlanReconfiguration.Response
#: History depth of the service's request reader and response writer (concurrent clients).
SERVICE_QUEUE_DEPTH = 1000
#: Wait for the feasibility node's goal response [s] per attempt, and the number of attempts.
GOAL_RESPONSE_TIMEOUT = 5.0
GOAL_ATTEMPTS = 3


class _Fail(Exception):
    """A failure with its response error code (internal to the node)."""

    def __init__(self, code, message):
        super().__init__(message)
        self.code = code


class _Lru(collections.OrderedDict):
    """Small thread-unsafe LRU mapping (callers hold the node lock)."""

    def __init__(self, size):
        super().__init__()
        self.size = size

    def get_touch(self, key):
        if key in self:
            self.move_to_end(key)
            return self[key]
        return None

    def put(self, key, value):
        self[key] = value
        self.move_to_end(key)
        while len(self) > self.size:
            self.popitem(last=False)


class PlannerNode(Node):
    """PlanReconfiguration service; maps from memory, the cache or the feasibility node."""

    def __init__(self, **kwargs):
        super().__init__('planner_node', **kwargs)
        d = ParameterDescriptor
        self.declare_parameter('cache_dir', '', d(
            type=ParameterType.PARAMETER_STRING, read_only=True,
            description='persistent map cache (empty = $RCDPR_CACHE or ~/.cache/rcdpr/maps); '
                        'may be shared with the feasibility node'))
        self.declare_parameter('data_dirs', [''], d(
            type=ParameterType.PARAMETER_STRING_ARRAY, read_only=True,
            description='directories problem files named in requests may lie in',
            additional_constraints='bundled cases are always allowed'))
        self.declare_parameter('robot_description', 'tubular-outer', d(
            type=ParameterType.PARAMETER_STRING, read_only=True,
            description='robot YAML (robot, layout, task) or bundled case for ROS-terms problems'))
        self.declare_parameter('feasibility_action', 'compute_feasibility_map', d(
            type=ParameterType.PARAMETER_STRING, read_only=True,
            description='name of the ComputeFeasibilityMap action server'))
        self.declare_parameter('fetch_map', True, d(
            type=ParameterType.PARAMETER_BOOL, read_only=True,
            description='ask for the map arrays in the action result (nodes on different '
                        'machines without a shared cache_dir)'))
        self.declare_parameter('map_timeout', 600.0, d(
            type=ParameterType.PARAMETER_DOUBLE,
            description='default max wait for a feasibility map [s]',
            floating_point_range=[FloatingPointRange(from_value=0.1, to_value=86400.0)]))
        self.declare_parameter('server_timeout', 10.0, d(
            type=ParameterType.PARAMETER_DOUBLE,
            description='max wait for the feasibility action server to appear [s]',
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=3600.0)]))
        self.declare_parameter('frame_id', 'base', d(
            type=ParameterType.PARAMETER_STRING, read_only=True,
            description='frame id of the plan poses (base frame F_b)'))
        self.declare_parameter('max_maps_in_memory', 4, d(
            type=ParameterType.PARAMETER_INTEGER, read_only=True,
            description='feasibility maps kept in memory [-]',
            integer_range=[IntegerRange(from_value=1, to_value=1000, step=1)]))
        self.declare_parameter('metrics', '', d(
            type=ParameterType.PARAMETER_STRING, read_only=True,
            description=fconv.METRICS_DESCRIPTION))
        self.declare_parameter('num_threads', 48, d(
            type=ParameterType.PARAMETER_INTEGER, read_only=True,
            description='executor threads [-]: concurrent requests served (each waiting '
                        'request holds one)',
            integer_range=[IntegerRange(from_value=2, to_value=1024, step=1)]))

        p = self.get_parameter
        self.store = MapStore(p('cache_dir').value or default_root())
        self.data_dirs = [x for x in p('data_dirs').value if x]
        self.robot = load_robot_description(p('robot_description').value)
        self.fetch_map = p('fetch_map').value
        self.frame_id = p('frame_id').value
        self.settings = fconv.map_settings(p('metrics').value)

        self._lock = threading.Lock()
        self._maps = _Lru(p('max_maps_in_memory').value)   # key -> FeasibilityMap
        self._problems = _Lru(64)                          # request digest -> (problem, path, key)
        self._by_key = _Lru(256)                           # key -> (problem, path)
        self._plans = _Lru(256)                            # (key, args) -> ReconfigurationPlan
        self._inflight = {}                                # map key -> (Event, outcome)
        self._planning = {}                                # plan args -> threading.Event
        self._group = ReentrantCallbackGroup()
        self._client = ActionClient(self, ComputeFeasibilityMap, p('feasibility_action').value,
                                    callback_group=self._group)
        # One response writer serves every client: with the default depth of 10 a burst of
        # answers (all requests waiting for one map are released together) overwrites unacked
        # responses, and a burst of requests overflows the request reader. Keep up to 1000.
        qos = QoSProfile(depth=SERVICE_QUEUE_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
        self._srv = self.create_service(PlanReconfiguration, 'plan_reconfiguration',
                                        self.on_request, qos_profile=qos,
                                        callback_group=self._group)
        self._cfg_srv = self.create_service(GetConfiguration, 'get_configuration',
                                            self.on_get_configuration,
                                            callback_group=self._group)
        self.get_logger().info(f'map cache {self.store.root}, data dirs {self.data_dirs}')

    # ------------------------------------------------------------------ services
    def on_get_configuration(self, request, response):
        """Configuration ``index`` of a case (empty case name: the robot description)."""
        G = GetConfiguration.Response
        try:
            if request.case_name:
                configs = resolve_case(request.case_name, self.data_dirs).configurations()
            else:
                configs = self._robot_configurations()
            if request.index >= configs.n_configs:
                response.error_code = G.INDEX_OUT_OF_RANGE
                response.error_msg = (f'index {request.index} out of range '
                                      f'[0, {configs.n_configs})')
                return response
            response.configuration = conv.configuration_to_msg(configs, request.index)
        except (UnknownCaseError, FileNotAllowedError) as exc:
            response.error_code, response.error_msg = G.UNKNOWN_CASE, str(exc)
        except Exception as exc:  # noqa: B902 -- the node keeps serving
            response.error_code, response.error_msg = G.UNKNOWN, f'{type(exc).__name__}: {exc}'
        return response

    def _robot_configurations(self):
        from rcdpr.model import ConfigurationSet, Layout
        with self._lock:
            if getattr(self, '_robot_configs', None) is None:
                self._robot_configs = ConfigurationSet(Layout.model_validate(self.robot['layout']))
            return self._robot_configs

    def on_request(self, request, response):
        """Answer one request; every failure becomes an error code (never raises)."""
        t0 = time.perf_counter()
        try:
            args = self._check_args(request)
            if request.map_id:
                key = request.map_id
                with self._lock:
                    known = self._by_key.get_touch(key)
                if known is None:
                    raise _Fail(Response.UNKNOWN_MAP,
                                f'map {key!r} is unknown to this planner; send the problem once')
                problem, path = known
            else:
                problem, path, key = self._problem(request.problem)
            timeout = conv.duration_from_msg(request.timeout) or \
                self.get_parameter('map_timeout').value
            fmap, from_cache = self._map(None if request.map_id else request.problem, key,
                                         timeout)
            response.plan = self._plan(problem, path, key, fmap, args)
            response.plan.task_id = request.task_id
            response.plan.header.stamp = self.get_clock().now().to_msg()
            response.map_from_cache = from_cache
        except _Fail as exc:
            response.error_code, response.error_msg = exc.code, str(exc)
        except FileNotAllowedError as exc:
            response.error_code, response.error_msg = Response.FILE_NOT_ALLOWED, str(exc)
        except UnknownCaseError as exc:
            response.error_code, response.error_msg = Response.UNKNOWN_CASE, str(exc)
        except ProblemError as exc:
            response.error_code, response.error_msg = Response.INVALID_PROBLEM, str(exc)
        except PlanningError as exc:
            response.error_code, response.error_msg = Response.NO_PLAN, str(exc)
        except MapStoreError as exc:
            response.error_code, response.error_msg = Response.MAP_FAILED, str(exc)
        except Exception as exc:  # noqa: B902 -- the node keeps serving
            self.get_logger().error(f'request failed: {exc!r}')
            response.error_code = Response.UNKNOWN
            response.error_msg = f'{type(exc).__name__}: {exc}'
        if response.error_code != Response.NONE:
            response.plan = type(response.plan)()
            self.get_logger().warn(f'request refused ({response.error_code}): '
                                   f'{response.error_msg}', throttle_duration_sec=1.0)
        response.planning_time = conv.duration_to_msg(time.perf_counter() - t0)
        return response

    def _check_args(self, request):
        objective = request.objective or 'mu1'
        try:
            costs.parse_objective(objective)
        except ProblemError as exc:
            raise _Fail(Response.INVALID_OBJECTIVE, f'objective: {exc.problem}') from None
        planner = request.planner or 'paper'
        if planner not in ('paper', 'exact'):
            raise _Fail(Response.INVALID_PARAMETER,
                        f"planner: must be 'paper' or 'exact', got {planner!r}")
        h1 = int(request.h1) or 20
        h2 = 0.25 if math.isnan(request.h2) else float(request.h2)
        if not 0.0 <= h2 <= 1.0:
            raise _Fail(Response.INVALID_PARAMETER,
                        f'h2: must be in [0, 1] (fraction of feasible points), got {h2!r}')
        if request.budget < -1:
            raise _Fail(Response.INVALID_PARAMETER,
                        f'budget: must be >= 0, or -1 for none, got {request.budget}')
        budget = None if request.budget < 0 else int(request.budget)
        return objective, planner, budget, h1, h2

    # ------------------------------------------------------------------ problem and map
    def _problem(self, msg):
        if msg.case_name:
            # bundled cases are immutable; a YAML file may be edited, so it is read every time
            digest = 'case:' + msg.case_name if msg.case_name in bundled_cases() else None
        else:
            digest = hashlib.sha256(serialize_message(msg)).hexdigest()
        with self._lock:
            hit = self._problems.get_touch(digest) if digest else None
        if hit is not None:
            return hit
        problem = conv.problem_from_msg(msg, self.robot, self.data_dirs)
        path = resolve_path(problem)
        key = map_key(problem, path, self.settings)
        with self._lock:
            if digest:
                self._problems.put(digest, (problem, path, key))
            self._by_key.put(key, (problem, path))
        return problem, path, key

    def _map(self, problem_msg, key, timeout):
        """The map of ``key`` and whether it was cached (memory or disk) before this call."""
        with self._lock:
            fmap = self._maps.get_touch(key)
        if fmap is not None:
            return fmap, True
        fmap = self.store.load(key)
        if fmap is not None:
            with self._lock:
                self._maps.put(key, fmap)
            return fmap, True
        if problem_msg is None:
            raise _Fail(Response.UNKNOWN_MAP, f'map {key!r} is no longer cached; send the problem')
        # one goal per missing map: the first request sends it, the others wait for it and
        # share its outcome (the map, or the owner's failure)
        with self._lock:
            shared = self._inflight.get(key)
            owner = shared is None
            if owner:
                shared = self._inflight[key] = (threading.Event(), {})
        event, outcome = shared
        try:
            if owner:
                self._request_map(problem_msg, key, timeout)
            elif not event.wait(timeout):
                raise _Fail(Response.TIMEOUT, f'feasibility map not ready within {timeout} s')
            elif 'error' in outcome:
                raise _Fail(*outcome['error'])
        except _Fail as exc:
            if owner:
                outcome['error'] = (exc.code, str(exc))
            raise
        finally:
            if owner:
                with self._lock:
                    self._inflight.pop(key, None)
                event.set()
        with self._lock:
            fmap = self._maps.get_touch(key)
        if fmap is None:
            fmap = self.store.load(key)
        if fmap is None:
            raise _Fail(Response.MAP_FAILED, 'the feasibility node reported the map '
                                             f'{key[:12]} but it is neither in {self.store.root} '
                                             'nor in the result (set fetch_map)')
        with self._lock:
            self._maps.put(key, fmap)
        return fmap, False

    def _request_map(self, problem_msg, key, timeout):
        if not self._client.wait_for_server(
                timeout_sec=self.get_parameter('server_timeout').value):
            raise _Fail(Response.FEASIBILITY_UNAVAILABLE,
                        'the feasibility action server is not available')
        deadline = time.monotonic() + timeout
        goal = ComputeFeasibilityMap.Goal(problem=problem_msg, return_map=self.fetch_map)
        self.get_logger().info(f'requesting map {key[:12]} from the feasibility node')
        # The goal response can be lost right after a server (re)start, before its response
        # writer matched our reader (ros2/ros2#1253), or go to a killed server whose endpoints
        # linger until their lease expires: wait GOAL_RESPONSE_TIMEOUT per attempt and resend.
        for _attempt in range(GOAL_ATTEMPTS):
            done, answered, box = threading.Event(), threading.Event(), {}

            def on_result(fut, box=box, done=done):
                box['result'] = fut.result()
                done.set()

            def on_goal(fut, box=box, done=done, answered=answered):
                handle = fut.result()
                box['handle'] = handle
                answered.set()
                if not handle.accepted:
                    done.set()
                    return
                handle.get_result_async().add_done_callback(on_result)

            self._client.send_goal_async(goal).add_done_callback(on_goal)
            if answered.wait(min(GOAL_RESPONSE_TIMEOUT, max(deadline - time.monotonic(), 0))):
                break
        else:
            raise _Fail(Response.FEASIBILITY_UNAVAILABLE,
                        f'the feasibility node did not answer the goal ({GOAL_ATTEMPTS} attempts)')
        if not done.wait(max(deadline - time.monotonic(), 0.0)):
            handle = box.get('handle')
            if handle is not None and handle.accepted:
                handle.cancel_goal_async()
            raise _Fail(Response.TIMEOUT, f'feasibility map not ready within {timeout} s')
        if 'result' not in box:
            raise _Fail(Response.MAP_FAILED, 'the feasibility node rejected the goal')
        result = box['result'].result
        if result.error_code != ComputeFeasibilityMap.Result.NONE:
            raise _Fail(Response.MAP_FAILED, f'feasibility node error {result.error_code}: '
                                             f'{result.error_msg}')
        if result.map_id != key:
            raise _Fail(Response.MAP_FAILED, f'feasibility node computed map {result.map_id[:12]}'
                                             f', expected {key[:12]} (different core versions?)')
        fmap = fconv.map_from_data_msg(result.map)
        if fmap is not None:
            fmap.key = key
            try:
                self.store.save(fmap, key)
            except OSError as exc:
                self.get_logger().warn(f'cannot store map {key[:12]}: {exc}')
            with self._lock:
                self._maps.put(key, fmap)

    # ------------------------------------------------------------------ plans
    def _plan(self, problem, path, key, fmap, args):
        memo = (key,) + tuple(args)
        while True:
            with self._lock:
                hit = self._plans.get_touch(memo)
                if hit is not None:
                    return _copy(hit)
                event = self._planning.get(memo)
                if event is None:
                    event = self._planning[memo] = threading.Event()
                    break
            event.wait()
        try:
            objective, planner, budget, h1, h2 = args
            try:
                result = core_plan(problem, fmap, objective, planner=planner, budget=budget,
                                   h1=h1, h2=h2)
            except ProblemError as exc:
                code = Response.INVALID_OBJECTIVE if exc.field == 'cost' else \
                    Response.INVALID_PARAMETER
                raise _Fail(code, str(exc)) from None
            msg = conv.plan_to_msg(result, problem.configurations(), path.positions,
                                   path.rotations, map_id=key, frame_id=self.frame_id,
                                   h1=h1, h2=h2, budget=budget)
            with self._lock:
                self._plans.put(memo, msg)
            return _copy(msg)
        finally:
            with self._lock:
                self._planning.pop(memo, None)
            event.set()


def _copy(msg):
    from rclpy.serialization import deserialize_message
    return deserialize_message(serialize_message(msg), type(msg))



def main(args=None):
    rclpy.init(args=args)
    node = None
    executor = None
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
            node.destroy_node()
        if executor is not None:
            executor.shutdown(timeout_sec=5.0)
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
