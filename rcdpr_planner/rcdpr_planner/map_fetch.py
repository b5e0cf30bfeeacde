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
dead server within seconds; a missing heartbeat can (issue 14, D3).
"""

import threading
import time

from rcdpr.app.planning import FetchRetry, MapFetchError, MapTimeout, MapUnavailable
from rcdpr_feasibility import conversions as fconv
from rcdpr_msgs.action import ComputeFeasibilityMap
from builtin_interfaces.msg import Time

#: Wait for the feasibility node's goal response per attempt [s].
GOAL_RESPONSE_TIMEOUT = 5.0


class Heartbeat:
    """Liveness of the feasibility node: its heartbeat came within ``timeout`` [s]."""

    def __init__(self, node, topic, timeout, callback_group=None):
        self.timeout = float(timeout)
        self._last = None                          # time.monotonic() of the last heartbeat
        node.create_subscription(Time, topic, self._beat, 1, callback_group=callback_group)

    def _beat(self, _msg):
        self._last = time.monotonic()

    def alive(self):
        last = self._last
        return last is not None and time.monotonic() - last < self.timeout


class ActionMapFetch:
    """One map fetch attempt through the ComputeFeasibilityMap action (arrays in the result
    when ``fetch_arrays``, else from ``store``, a cache directory shared with the node).
    """

    def __init__(self, node, client, store, fetch_arrays):
        self._node, self._client, self.store = node, client, store
        self.fetch_arrays = bool(fetch_arrays)

    def __call__(self, problem_msg, key, timeout, abort):
        """One attempt at the map of ``key`` from the feasibility node (the service's fetch).

        The goal response can be lost right after a server (re)start, before its response
        writer matched our reader (ros2/ros2#1253), or go to a killed server whose endpoints
        linger until their lease expires: no answer within ``GOAL_RESPONSE_TIMEOUT`` raises
        :class:`FetchRetry` and the service sends the goal again. ``abort`` (set by the service:
        the node died, timeout, shutdown) ends every wait here within 0.1 s.
        """
        deadline = time.monotonic() + timeout
        if not self._client.wait_for_server(timeout_sec=min(timeout, 5.0)):
            raise MapUnavailable('the feasibility action server is not available')
        self._node.get_logger().info(f'requesting map {key[:12]} from the feasibility node')
        done, answered, box = threading.Event(), threading.Event(), {}

        def on_result(fut):
            box['result'] = fut.result()
            done.set()

        def on_goal(fut):
            box['handle'] = handle = fut.result()
            answered.set()
            if handle.accepted:
                handle.get_result_async().add_done_callback(on_result)
            else:
                done.set()

        goal = ComputeFeasibilityMap.Goal(problem=problem_msg, return_map=self.fetch_arrays)
        self._client.send_goal_async(goal).add_done_callback(on_goal)
        if not _wait(answered, abort, min(GOAL_RESPONSE_TIMEOUT, timeout)):
            raise FetchRetry('the feasibility node did not answer the goal')
        if not _wait(done, abort, max(deadline - time.monotonic(), 0.0)):
            box['handle'].cancel_goal_async()
            raise MapTimeout(f'feasibility map not ready within {timeout} s')
        if 'result' not in box:
            raise MapFetchError('the feasibility node rejected the goal')
        result = box['result'].result
        if result.error_code != ComputeFeasibilityMap.Result.NONE:
            raise MapFetchError(f'feasibility node error {result.error_code}: '
                                f'{result.error_msg}')
        if result.map_id != key:
            raise MapFetchError(f'feasibility node computed map {result.map_id[:12]}, '
                                f'expected {key[:12]} (different core versions?)')
        fmap = fconv.map_from_data_msg(result.map) or self.store.load(key)
        if fmap is None:
            raise MapFetchError(f'the feasibility node reported the map {key[:12]} but it is '
                                f'neither in {self.store.root} nor in the result (set '
                                'fetch_map)')
        return fmap


def _wait(event, abort, timeout):
    """``event.wait(timeout)`` that also ends (False) within 0.1 s once ``abort`` is set."""
    end = time.monotonic() + timeout
    while not abort.is_set():
        if event.wait(min(0.1, max(end - time.monotonic(), 0.0))):
            return True
        if time.monotonic() >= end:
            return False
    return event.is_set()
