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
"""Simulated pulley controllers: carry out each exit-point move in its expected duration, ack.

Subscribes to ``rcdpr/exit_point_changes`` (``ExitPointMove``; reliable, transient-local: a
driver started late still receives the pending request) and, for a move it has not handled yet,
publishes a ``ReconfigurationAck`` on ``rcdpr/reconfiguration_done`` after the move's
``expected_duration`` times ``time_scale`` plus ``delay`` (a request without a move,
``position == NO_CHANGE``, takes ``delay``). The ack names the move's cable (``WHOLE_STEP`` for
a request without a move).
``behaviour`` makes it fail (``success = false`` with ``fail_message``) or stay silent, from
step ``from_step`` on — for the executor's reliability tests.
"""

from __future__ import annotations

import sys
import threading

from rcdpr_msgs.msg import ExitPointMove, ReconfigurationAck
from rcdpr_ros import topics as T
from rcdpr_ros.node import serve
from rcdpr_ros.parameters import declare
from rclpy.node import Node

BEHAVIOURS = ('ack', 'fail', 'silent')


class SimPulleyDriver(Node):
    """Acknowledges (or fails, or ignores) every reconfiguration request."""

    def __init__(self, **kwargs):
        super().__init__('rcdpr_sim_pulley_driver', **kwargs)
        declare(self, 'delay', 0.2, 'time added to every request: the whole time of a '
                'request without a move [s]', range=(0.0, 3600.0), read_only=False)
        declare(self, 'time_scale', 1.0, 'factor on a move\'s expected_duration (1 = the pulley '
                'travels at the executor\'s pulley_speed) [-]', range=(0.0, 100.0),
                read_only=False)
        declare(self, 'behaviour', 'ack', 'ack | fail | silent, from step from_step on [-]',
                constraints='one of ack, fail, silent')
        declare(self, 'from_step', 0, 'first step (0-based) the behaviour applies to; earlier '
                'steps are acknowledged normally [-]', range=(0, 1_000_000), read_only=False)
        declare(self, 'fail_message', 'pulley 3 jammed', 'reason reported when behaviour is '
                'fail [-]', read_only=False)
        self.behaviour = self.get_parameter('behaviour').value
        if self.behaviour not in BEHAVIOURS:
            raise ValueError(f'behaviour: must be one of {BEHAVIOURS}, got {self.behaviour!r}')
        self._lock = threading.Lock()
        self._handled: set = set()
        self._timers: list = []
        self.n_requests = 0
        self.pub = self.create_publisher(ReconfigurationAck, T.RECONFIGURATION_DONE, T.ACKS)
        self.sub = self.create_subscription(ExitPointMove, T.EXIT_POINT_CHANGES,
                                            self._on_request, T.LATCHED)
        self.get_logger().info(f'sim pulley driver ready (behaviour {self.behaviour}, delay '
                               f'{self.get_parameter("delay").value} s)')

    def _on_request(self, req: ExitPointMove):
        step = int(req.step)
        move = req.position != ExitPointMove.NO_CHANGE
        # the stamp tells a re-delivered request (late join, same message) from a new task
        # that reuses a task id
        key = (req.task_id, step, req.position, req.header.stamp.sec, req.header.stamp.nanosec)
        with self._lock:
            if key in self._handled:
                return
            self._handled.add(key)
            self.n_requests += 1
        expected = req.expected_duration.sec + 1e-9 * req.expected_duration.nanosec
        f, t = req.from_position, req.to_position
        self.get_logger().info(
            f'request task={req.task_id} step={step} '
            + (f'move {req.position + 1}/{req.n_moves} cable{req.cable}:({f.x:.2f},{f.y:.2f},'
               f'{f.z:.2f})->({t.x:.2f},{t.y:.2f},{t.z:.2f}) expected {expected:.2f} s '
               f'supported={req.platform_supported}' if move else 'no move (configuration '
               f'{req.configuration.index})'))
        mode = self.behaviour if step >= self.get_parameter('from_step').value else 'ack'
        if mode == 'silent':
            self.get_logger().info(f'staying silent on step {step}')
            return
        delay = float(self.get_parameter('delay').value) + (
            expected * float(self.get_parameter('time_scale').value) if move else 0.0)

        def fire():
            timer.cancel()                                   # one shot
            with self._lock:
                self._timers.remove(timer)
            self.destroy_timer(timer)
            ack = ReconfigurationAck()
            ack.header.stamp = self.get_clock().now().to_msg()
            ack.header.frame_id = req.header.frame_id
            ack.task_id, ack.step = req.task_id, step
            ack.cable = int(req.cable) if move else ack.WHOLE_STEP
            ack.success = mode == 'ack'
            ack.message = '' if ack.success else self.get_parameter('fail_message').value
            self.pub.publish(ack)
            self.get_logger().info(f'ack task={req.task_id} step={step} cable={ack.cable} '
                                   f'success={ack.success}')

        timer = self.create_timer(max(delay, 1e-3), fire)
        with self._lock:
            self._timers.append(timer)


def main(args=None):
    # one callback group (the node's default): its callbacks never overlap, as with rclpy.spin
    return serve(SimPulleyDriver, 'sim_pulley_driver', threads=1, args=args)


if __name__ == '__main__':
    sys.exit(main())
