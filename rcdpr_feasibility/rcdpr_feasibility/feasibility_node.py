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

"""Feasibility node: serves ``rcdpr_msgs/action/ComputeFeasibilityMap`` (paper §3.6).

A thin adapter around :func:`rcdpr.mapping.engine.compute_map` and :class:`rcdpr.mapping.store.MapStore`:

* the queue, turn and cancel policy is :class:`rcdpr.app.maps.MapService`: maps are computed
  **one at a time** in arrival order, up to ``max_queued_goals`` wait (feedback
  ``STATE_QUEUED`` with their queue position), a goal for a further map ends at once with
  ``BUSY`` -- two maps are never interleaved; a goal for a map that is being computed or waits
  joins that computation (a client that timed out and sent its goal again costs no second
  computation), which stops only when no goal waits for it any more;
* feedback is the map engine's progress (fraction of configurations done, ETA), and the same
  progress is logged at most every ``progress_log_period``;
* before a map starts its time is estimated (poses x the per-pose time measured on a sample,
  logged) and a map estimated above ``time_limit`` is refused (INVALID_PROBLEM, the message
  gives the estimate and the limit);
* cancelling the last goal of a map stops the engine between chunks; nothing of it stays in
  the cache (no map file, the chunk work directory is removed);
* maps are cached persistently under ``cache_dir`` (default ``$RCDPR_CACHE`` or
  ``~/.cache/rcdpr/maps``), keyed by content hash, so a restarted node serves them at once;
* files named in goals are resolved only inside ``data_dirs`` (bundled cases always allowed);
* the action is served as ``action_name`` (default ``rcdpr/compute_feasibility_map``, relative to
  the node's namespace; rcl does not remap action names, so this parameter is how to rename
  it), and a heartbeat (``builtin_interfaces/Time``, the node's clock) goes to
  ``<action_name>/heartbeat`` (the same name expanded in the same namespace, plus
  ``/heartbeat``) every ``heartbeat_period``, from its own callback group while maps are
  computed: the planner's sign of life of this node (DDS notices a killed node only after its
  20 s lease);
* admission (``rcdpr.admission``) compares the map's memory estimate with ``memory_budget``
  before allocating (INVALID_PROBLEM); a computation past ``compute_timeout`` stops between
  chunks (CANCELLED, the message names the deadline).
"""

import os
import sys
import threading
import time

from rcdpr.app.maps import MapService
from rcdpr.app.requests import load_robot_description
from rcdpr import admission
from rcdpr.mapping.store import default_root, MapStore
from rcdpr.progress import log_reporter
from rcdpr_feasibility import conversions as conv
from rcdpr_msgs.action import ComputeFeasibilityMap
from rcdpr_ros import errors, topics as T
from rcdpr_ros.maps import map_settings, map_to_data_msg, METRICS_DESCRIPTION
from rcdpr_ros.node import serve
from rcdpr_ros.parameters import declare, declare_memory_budget, declare_time_limit
from rcdpr_ros.problems import problem_from_msg
from builtin_interfaces.msg import Time
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.node import Node

Result = ComputeFeasibilityMap.Result
Feedback = ComputeFeasibilityMap.Feedback
#: How long a finished goal's result is kept for a late ``get_result`` [s]. rclpy keeps the goal
#: handle, and with it the goal's whole request message, that long (default 900 s): a
#: 1 M-triangle goal is ~210 MB once deserialized, so 15 minutes of them would take the node
#: past any memory bound. ASSUMPTION: clients ask for the result as soon as the goal is
#: accepted (the planner, ``ActionClient.get_result_async`` users), so 15 s is ample for a late
#: fetch.
RESULT_TIMEOUT = 15


class FeasibilityNode(Node):
    """Action server computing feasibility maps on request, with a persistent cache."""

    def __init__(self, **kwargs):
        super().__init__('feasibility_node', **kwargs)
        cache_dir = declare(self, 'cache_dir', '', 'directory of the persistent map cache '
                            '(empty = $RCDPR_CACHE or ~/.cache/rcdpr/maps)')
        self.data_dirs = [d for d in declare(
            self, 'data_dirs', [''], 'directories problem files named in goals may lie in',
            constraints='bundled cases are always allowed; other files only inside these '
                        'directories (symlinks resolved)') if d]
        self.robot = load_robot_description(declare(
            self, 'robot_file', 'tubular-outer', 'robot YAML (robot, layout, task '
            'sections) or bundled case used for problems sent in ROS terms'))
        workers = declare(self, 'workers', 0, 'threads of the map engine [-] (0 = all '
                          'usable cores)', range=(0, 256)) or None
        chunk_size = declare(self, 'chunk_size', 0, 'configurations per chunk [-] (0 = '
                             'from the available memory); progress and cancellation act '
                             'between chunks', range=(0, 10000000)) or None
        max_queued = declare(self, 'max_queued_goals', 8, 'maps whose computation may wait '
                             'behind the running one [-]; a goal for another map ends with '
                             'BUSY, a goal for a map being computed or queued joins it',
                             range=(0, 1000))
        settings = map_settings(declare(self, 'metrics', '', METRICS_DESCRIPTION))
        period = declare(self, 'heartbeat_period', 0.5, 'period of the heartbeat on '
                         '<action_name>/heartbeat [s] (the planner\'s '
                         'liveness_timeout must be several periods)', range=(0.01, 60.0))
        declare_memory_budget(self, 'one map computation')
        declare_time_limit(self)
        log_period = declare(self, 'progress_log_period', 10.0, 'least time between two '
                             'progress lines of a map in the log [s]', range=(0.1, 3600.0))
        compute_timeout = declare(self, 'compute_timeout', 0.0, 'deadline of one map '
                                  'computation [s] (0 = none), from its start; checked '
                                  'between chunks', range=(0.0, 604800.0)) or None
        self.store = MapStore(cache_dir or default_root())
        log = self.get_logger()
        self.maps = MapService(
            self.store, settings, max_queued=max_queued, workers=workers, chunk_size=chunk_size,
            compute_timeout=compute_timeout, log=log.error,
            progress=lambda req: log_reporter(lambda line: log.info(f'{req.problem.name!r}: '
                                                                    f'{line}'), log_period),
            on_estimate=lambda req, e: log.info(
                f'{req.problem.name!r}: {e}; time limit '
                f'{admission.human_seconds(admission.time_limit())}'))
        action = declare(self, 'action_name', T.COMPUTE_FEASIBILITY_MAP, 'name of the '
                         'ComputeFeasibilityMap action served (the planner\'s '
                         'feasibility_action); the heartbeat is <action_name>/heartbeat')
        action = self.resolve_topic_name(action, only_expand=True)   # as the action server
        self._server = ActionServer(
            self, ComputeFeasibilityMap, action,
            execute_callback=self.execute, goal_callback=self.on_goal,
            cancel_callback=self.on_cancel, callback_group=ReentrantCallbackGroup(),
            result_timeout=RESULT_TIMEOUT)
        beat = self.create_publisher(Time, T.heartbeat(action), T.HEARTBEAT)
        self._heartbeat = self.create_timer(
            period, lambda: beat.publish(self.get_clock().now().to_msg()),
            callback_group=MutuallyExclusiveCallbackGroup())
        self.get_logger().info(f'map cache {self.store.root}, data dirs {self.data_dirs}')

    # ------------------------------------------------------------------ callbacks
    def on_goal(self, goal_request):
        """Accept every goal: bad ones end with an error code and message in the result."""
        return GoalResponse.ACCEPT

    def on_cancel(self, goal_handle):
        return CancelResponse.ACCEPT

    def execute(self, goal_handle):
        """Answer from the cache at once, else join or queue the map's computation. Never
        raises.
        """
        t0 = time.perf_counter()
        try:
            problem = problem_from_msg(goal_handle.request.problem, self.robot, self.data_dirs)
            request = self.maps.lookup(problem)
        except Exception as exc:  # noqa: B902 -- never let execute raise (client would see 0)
            return self._fail(goal_handle, exc)
        try:
            fmap = self.maps.obtain(request, lambda: goal_handle.is_cancel_requested,
                                    conv.GoalFeedback(goal_handle))
        except Exception as exc:  # noqa: B902
            return self._fail(goal_handle, exc, Result.COMPUTE_FAILED)
        return self._succeed(goal_handle, problem, request.key, fmap, t0)

    def _succeed(self, goal_handle, problem, key, fmap, t0):
        seconds = time.perf_counter() - t0
        result = Result(map_id=key, summary=conv.summary_to_msg(fmap, seconds))
        if goal_handle.request.return_map:
            result.map = map_to_data_msg(fmap)
        goal_handle.succeed()
        self.get_logger().info(
            f'map {key[:12]} of {problem.name!r}: {fmap.n_configs} x {fmap.n_points}, '
            f'{"cache hit" if fmap.meta.get("cache_hit") else "computed"} in {seconds:.2f} s')
        return result

    def _fail(self, goal_handle, exc, default=Result.UNKNOWN):
        code, message = conv.error_code_of(exc, default), errors.error_message_of(exc)
        if errors.is_internal(exc):
            self.get_logger().error(f'goal failed: {exc!r}')
        result = Result(error_code=code, error_msg=message)
        if code == Result.CANCELLED and goal_handle.is_cancel_requested:
            goal_handle.canceled()
        else:
            goal_handle.abort()
        self.get_logger().warn(f'goal ended with error {code}: {message}')
        return result


def main(args=None):
    """Serve until SIGINT / shutdown; gone within about 1 s even while a map is computed."""
    code = serve(FeasibilityNode, 'feasibility_node', threads=16,
                 stop=lambda node: node.maps.close(), args=args)   # running and queued goals stop
    if any(t.is_alive() and not t.daemon for t in threading.enumerate()
           if t is not threading.current_thread()):
        # A chunk still being computed would hold the exit until it ends (the executor's
        # threads are joined at exit, and cancellation acts between chunks). Its finished
        # chunks are on disk and a killed map resumes from them identically (MapStore), so
        # leave now: SIGINT stops the node within 2 s.
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


if __name__ == '__main__':
    sys.exit(main())
