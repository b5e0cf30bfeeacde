"""Test peer: N client nodes in one process, each sending R PlanReconfiguration requests at once.

Usage: plan_clients.py N R JSON_REQUEST
Prints ``RESULT {"answers": [[error_code, error_msg, digest, seconds], ...]}``.
"""

import json
import sys
import threading
import time
from pathlib import Path

import rclpy
from rclpy.executors import MultiThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy

sys.path.insert(0, str(Path(__file__).parent))
from clientlib import plan_digest  # noqa: E402

from rcdpr_msgs.msg import ProblemDescription  # noqa: E402
from rcdpr_msgs.srv import PlanReconfiguration  # noqa: E402


def main():
    n_clients, n_requests = int(sys.argv[1]), int(sys.argv[2])
    fields = json.loads(sys.argv[3])
    rclpy.init()
    nodes = [rclpy.create_node(f"plan_client_{k}") for k in range(n_clients)]
    executor = MultiThreadedExecutor(num_threads=8)
    for n in nodes:
        executor.add_node(n)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    # Fast DDS delivers every response of the service to every client's reader, which then
    # filters its own: with the default depth 10 a burst of answers (20 requests released when
    # the map arrives) can push a client's own answer out of its history. Keep 1000.
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    clients = [n.create_client(PlanReconfiguration, "rcdpr/plan_reconfiguration", qos_profile=qos)
               for n in nodes]
    for c in clients:
        if not c.wait_for_service(timeout_sec=30.0):
            print("RESULT " + json.dumps({"error": "no service"}), flush=True)
            return 1
    # Warm-up: Fast DDS may drop the response to a fresh client's first request when the
    # server's response writer has not matched the client's reader yet (ros2/ros2#1253,
    # ros2/rmw_fastrtps#418). One cheap request per client, retried, completes the matching
    # before the measured burst (an unknown objective is refused at once, without any map).
    for c in clients:
        for _attempt in range(20):
            ev = threading.Event()
            fut = c.call_async(PlanReconfiguration.Request(objective="warm-up", budget=-1))
            fut.add_done_callback(lambda _f, ev=ev: ev.set())
            if ev.wait(3.0):
                break
            c.remove_pending_request(fut)
        else:
            print("RESULT " + json.dumps({"error": "warm-up never answered"}), flush=True)
            return 1
    answers = []
    lock = threading.Lock()
    start = threading.Barrier(n_clients)

    def run(client):
        start.wait()
        for _k in range(n_requests):
            req = PlanReconfiguration.Request(problem=ProblemDescription(
                case_name=fields["case_name"]), objective=fields.get("objective", "mu1"),
                h1=fields.get("h1", 0), h2=fields.get("h2", float("nan")), budget=-1,
                task_id="concurrent")
            t0 = time.monotonic()
            done = threading.Event()
            fut = client.call_async(req)
            fut.add_done_callback(lambda _f: done.set())
            if not done.wait(120.0):
                with lock:
                    answers.append([-1, "timeout", None, 120.0])
                continue
            resp = fut.result()
            with lock:
                answers.append([resp.error_code, resp.error_msg,
                                plan_digest(resp.plan) if resp.error_code == 0 else None,
                                time.monotonic() - t0])

    threads = [threading.Thread(target=run, args=(c,)) for c in clients]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    print("RESULT " + json.dumps({"answers": answers}), flush=True)
    # stop spinning before destroying the nodes (destroying them under a spinning executor
    # aborts the process in rclpy's C++ layer)
    executor.shutdown(timeout_sec=10.0)
    spinner.join(10.0)
    for n in nodes:
        n.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
