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
"""What the executor publishes, and its bag: every message of a task is published and recorded
under one lock, together with the acknowledgements of that task (:class:`TaskRecorder`).
"""

from __future__ import annotations

import threading

from rcdpr.execution import bag as B
from rclpy.serialization import serialize_message


class TaskRecorder:
    """The publishers ``{bag topic key: publisher}``, the running task's bag and its acks.

    ``received``: ``{bag topic key: resolved topic name}`` of the subscriptions whose messages
    are recorded too (the acknowledgements, :data:`rcdpr.execution.bag.TOPIC_ACK`, at least).
    """

    def __init__(self, pubs: dict, received: dict):
        self.pubs, self.received = pubs, dict(received)
        self._lock = threading.Lock()
        self._cv = threading.Condition(self._lock)
        self.task_id, self.bag, self.acks = None, None, {}

    def start(self, task_id: str, bag) -> None:
        """Record the task ``task_id`` into ``bag`` (None: publish only)."""
        with self._lock:
            self.task_id, self.bag, self.acks = task_id, bag, {}

    def stop(self):
        """End the task; returns its bag (to be closed) or None."""
        with self._lock:
            bag, self.bag, self.task_id, self.acks = self.bag, None, None, {}
        return bag

    def _record(self, key: str, msg, stamp_ns: int) -> None:
        if self.bag is not None:
            topic = self.received[key] if key in self.received else self.pubs[key].topic_name
            self.bag.write(topic, stamp_ns, serialize_message(msg))

    def record(self, key: str, msg, stamp_ns: int) -> bool:
        """Record a received message (``key`` of ``received``) while a task runs; whether one
        runs.
        """
        with self._lock:
            if self.task_id is None:
                return False
            self._record(key, msg, stamp_ns)
            return True

    def publish(self, key: str, msg, stamp_ns: int, *more) -> None:
        """Publish ``msg`` on ``key`` (and each ``(key, msg)`` of ``more``, same stamp) and record
        them, atomically with respect to the acks.
        """
        with self._lock:
            for k, m in ((key, msg),) + more:
                self.pubs[k].publish(m)
                self._record(k, m, stamp_ns)

    def on_ack(self, msg, stamp_ns: int) -> None:
        """Keep and record an acknowledgement of the running task (others are ignored)."""
        with self._lock:
            if msg.task_id == self.task_id:
                self.acks.setdefault((int(msg.step), int(msg.cable)), msg)
                self._record(B.TOPIC_ACK, msg, stamp_ns)
                self._cv.notify_all()

    def ack(self, key, timeout: float):
        """The acknowledgement ``(step, cable)`` if it came or comes within ``timeout`` [s]."""
        with self._cv:
            if key not in self.acks and timeout > 0:
                self._cv.wait(timeout)
            return self.acks.get(key)

    def flush(self) -> None:
        with self._lock:
            if self.bag is not None:
                self.bag.flush()
