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

"""Running a node: the ``main()`` every rcdpr node shares.

:func:`serve` creates the node, spins it on a ``MultiThreadedExecutor`` (one thread: a
``SingleThreadedExecutor``) until SIGINT or an
external shutdown and cleans up in order: ``stop(node)`` first (it ends every wait of the node's
callbacks, so the executor's threads can be joined), then the executor, then ``finish(node)``
and ``destroy_node``. A core error while the node is built (a bad parameter) is one line on
stderr and exit code 2, never a traceback.
"""

import sys

from rcdpr.errors import RcdprError
import rclpy
from rclpy.executors import (ExternalShutdownException, MultiThreadedExecutor,
                              SingleThreadedExecutor)


def serve(make_node, name, threads=4, stop=None, finish=None, args=None):
    """Serve ``make_node()`` until shutdown; returns the exit code (0, or 2 on a bad setup).

    ``threads``: executor threads, or a callable ``(node) -> int`` (e.g. a parameter);
    ``stop`` / ``finish``: callables ``(node)`` run before / after the executor shuts down.
    """
    rclpy.init(args=args)
    node = executor = None
    try:
        node = make_node()
        n = threads(node) if callable(threads) else threads
        # one thread: the single-threaded executor, as rclpy.spin (rclpy warns about a
        # multi-threaded one of one thread): 190-210 us a JointState callback against
        # 355-540 us, measured with an empty callback at load 1-3; with the slower one the
        # 100 Hz checking winch driver lost 7 % of the demo's set-points at load ~4
        executor = (SingleThreadedExecutor() if n == 1
                    else MultiThreadedExecutor(num_threads=n))
        executor.add_node(node)
        print(f'{name} ready', flush=True)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RcdprError as exc:
        print(f'{name}: error: {exc}', file=sys.stderr, flush=True)
        return 2
    finally:
        if node is not None and stop is not None:
            stop(node)
        if executor is not None:
            executor.shutdown(timeout_sec=1.0)
        if node is not None:
            if finish is not None:
                finish(node)
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
