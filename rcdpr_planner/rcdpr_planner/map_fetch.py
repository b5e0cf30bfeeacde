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


"""The planner node's map source: the feasibility node's action, and its heartbeat.

:class:`ActionMapFetch` is the ``fetch`` of :class:`rcdpr.app.planning.PlanningService`
(one goal per attempt), :class:`Heartbeat` its ``alive``: the feasibility node publishes a
``builtin_interfaces/Time`` on ``<action>/heartbeat`` every ``heartbeat_period``. DDS itself
notices a SIGKILLed node only when its participant lease (20 s by default) runs out, and an
action server's endpoints linger as long, so ``ActionClient.server_is_ready()`` cannot tell a
dead server within seconds; a missing heartbeat can.
"""

import threading
import time

from builtin_interfaces.msg import Time
from rcdpr.app.planning import FetchRetry, MapFetchError, MapTimeout, MapUnavailable
from rcdpr_msgs.action import ComputeFeasibilityMap
from rcdpr_ros import topics as T
from rcdpr_ros.maps import map_from_data_msg
import rclpy
from rclpy.action import ActionClient
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor

#: Wait for the feasibility node's goal response per attempt [s].
GOAL_RESPONSE_TIMEOUT = 5.0
#: Executor threads of the map client node (action client + heartbeat) [-]: the heartbeat is
#: read while goal responses and a large result are handled.
MAP_CLIENT_THREADS = 4


class MapClient:
    """The planner's side of the feasibility node: a small node of its own
    (``<name>_map_client``) with the action client and the heartbeat, spun by its own executor
    thread, so that requests waiting in the planner's callbacks cannot starve them.
    """

    def __init__(self, node, action, store, fetch_arrays, liveness_timeout):
        action = node.resolve_topic_name(action, only_expand=True)   # as the action client
        self.node = rclpy.create_node(
            f'{node.get_name()}_map_client', namespace=node.get_namespace(),
            context=node.context, use_global_arguments=False, start_parameter_services=False)
        self.fetch = ActionMapFetch(node, ActionClient(
            self.node, ComputeFeasibilityMap, action, callback_group=ReentrantCallbackGroup()),
            store, fetch_arrays)
        # its own group and thread: a long result callback (a map of 168 MB) cannot delay it
        self.heartbeat = Heartbeat(self.node, T.heartbeat(action), liveness_timeout,
                                   MutuallyExclusiveCallbackGroup())
        self._executor = MultiThreadedExecutor(num_threads=MAP_CLIENT_THREADS,
                                               context=node.context)
        self._executor.add_node(self.node)
        threading.Thread(target=self._spin, name='map-client', daemon=True).start()

    def _spin(self):
        try:
            self._executor.spin()
        except ExternalShutdownException:
            pass

    def close(self):
        self._executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()


class Heartbeat:
    """Liveness of the feasibility node: its heartbeat came within ``timeout`` [s]."""

    def __init__(self, node, topic, timeout, callback_group=None):
        self.timeout = float(timeout)
        self._last = None                          # time.monotonic() of the last heartbeat
        node.create_subscription(Time, topic, self._beat, T.HEARTBEAT,
                                 callback_group=callback_group)

    def _beat(self, _msg):
        self._last = time.monotonic()

    def alive(self):
        last = self._last
        return last is not None and time.monotonic() - last < self.timeout


class _Goal:
    """One ComputeFeasibilityMap goal sent: its goal response and result, as they arrive."""

    def __init__(self):
        self.answered, self.done = threading.Event(), threading.Event()
        self.handle = self.result = None

    def on_goal(self, fut):
        self.handle = handle = fut.result()
        self.answered.set()
        if handle.accepted:
            handle.get_result_async().add_done_callback(self.on_result)
        else:
            self.done.set()

    def on_result(self, fut):
        self.result = fut.result()
        self.done.set()

    @property
    def running(self):
        return self.answered.is_set() and self.handle.accepted and not self.done.is_set()


class ActionMapFetch:
    """One map fetch attempt through the ComputeFeasibilityMap action (arrays in the result
    when ``fetch_arrays``, else from ``store``, a cache directory shared with the node).

    A retry reuses the goal of an earlier attempt that is still running (its answer came
    late) instead of sending another one: one computation per map, however often the
    service retries; goals still pending when a fetch ends for good are cancelled.
    """

    def __init__(self, node, client, store, fetch_arrays):
        self._node, self._client, self.store = node, client, store
        self.fetch_arrays = bool(fetch_arrays)
        self._lock = threading.Lock()
        self._goals = {}                           # map key -> goals sent, still pending

    def __call__(self, problem_msg, key, timeout, abort):
        """One attempt at the map of ``key`` from the feasibility node (the service's fetch).

        The goal response can be lost right after a server (re)start, before its response
        writer matched our reader (ros2/ros2#1253), or go to a killed server whose endpoints
        linger until their lease expires: no answer within ``GOAL_RESPONSE_TIMEOUT`` raises
        :class:`FetchRetry` and the service calls again; that attempt waits for the earlier
        goal if it has been accepted meanwhile, else sends one more. ``abort`` (set by the
        service: the node died, timeout, shutdown) ends every wait here within 0.1 s.
        """
        deadline = time.monotonic() + timeout
        with self._lock:
            goals = self._goals.setdefault(key, [])
            running = [g for g in goals if g.running]
        if not running:
            if not self._client.wait_for_server(timeout_sec=min(timeout, 5.0)):
                self._forget(key)
                raise MapUnavailable('the feasibility action server is not available')
            self._node.get_logger().info(f'requesting map {key[:12]} from the feasibility node')
            goal = _Goal()
            with self._lock:
                goals.append(goal)
            self._client.send_goal_async(ComputeFeasibilityMap.Goal(
                problem=problem_msg, return_map=self.fetch_arrays)).add_done_callback(
                    goal.on_goal)
        else:
            self._node.get_logger().info(f'waiting for the running goal of map {key[:12]}')

        def answered():
            return next((g for g in goals if g.answered.is_set()), None)

        if not _wait(answered, abort, min(GOAL_RESPONSE_TIMEOUT, timeout)):
            if abort.is_set():
                self._forget(key)
            raise FetchRetry('the feasibility node did not answer the goal')

        def finished():
            return next((g for g in goals if g.done.is_set()), None)

        try:
            if not _wait(finished, abort, max(deadline - time.monotonic(), 0.0)):
                raise MapTimeout(f'feasibility map not ready within {timeout} s')
            return self._map_of(finished(), key)
        finally:
            self._forget(key)

    def fetch_over(self, key):
        """The service is done with the map of ``key`` (it got it or gave up): cancel and
        forget the goals of ``key`` that are still pending.
        """
        self._forget(key)

    def _forget(self, key):
        with self._lock:
            goals = self._goals.pop(key, [])
        for g in goals:
            if g.running:
                g.handle.cancel_goal_async()

    def _map_of(self, goal, key):
        if goal.result is None:
            raise MapFetchError('the feasibility node rejected the goal')
        result = goal.result.result
        if result.error_code != ComputeFeasibilityMap.Result.NONE:
            raise MapFetchError(f'feasibility node error {result.error_code}: '
                                f'{result.error_msg}')
        if result.map_id != key:
            raise MapFetchError(f'feasibility node computed map {result.map_id[:12]}, '
                                f'expected {key[:12]} (different core versions?)')
        fmap = map_from_data_msg(result.map) or self.store.load(key)
        if fmap is None:
            raise MapFetchError(f'the feasibility node reported the map {key[:12]} but it is '
                                f'neither in {self.store.root} nor in the result (set '
                                'fetch_map)')
        return fmap


def _wait(found, abort, timeout):
    """Poll ``found()`` until it is truthy (True), ``timeout`` [s] passes or ``abort`` is set
    (False); within 20 ms.
    """
    end = time.monotonic() + timeout
    while not abort.is_set():
        if found():
            return True
        if time.monotonic() >= end:
            return False
        abort.wait(min(0.02, max(end - time.monotonic(), 0.0)))
    return bool(found())
