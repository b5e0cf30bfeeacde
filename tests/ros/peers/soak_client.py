"""Test peer of the soak test: one client process sending a mix of requests for a while.

Usage: soak_client.py INDEX N_CLIENTS SECONDS OUT_JSON EVIL_YAML
(the directory of ``EVIL_YAML`` also holds the files of :func:`kinds`)

Sends, one at a time and for ``SECONDS``, the request kinds of :func:`kinds` in turn: valid
plan requests, and hostile ones to both nodes. Client ``INDEX`` of ``N_CLIENTS``
starts at its share of the list (the clients send different kinds at the same moment) and
sends at least its share even when the time is up, so that every kind is sent on a loaded
machine; the :data:`HEAVY` kinds only in its first pass. Every wait is bounded
(:data:`ANSWER_TIMEOUT`); a request without an answer within
it is recorded as ``unanswered``. ``EVIL_YAML`` is a problem file inside the nodes'
``data_dirs`` whose ``path:`` names a file outside them (D4). Writes ``OUT_JSON``:
``{"answers": [[kind, error_code, error_msg, digest, seconds], ...], "unanswered": [...]}``
(``digest``: :func:`clientlib.plan_digest` of a plan, else null).
"""

import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from clientlib import case, plan_digest, RosClient, small_problem  # noqa: E402

from builtin_interfaces.msg import Duration  # noqa: E402
from geometry_msgs.msg import Point  # noqa: E402
from rcdpr_msgs.srv import PlanReconfiguration  # noqa: E402

#: Max wait for one answer [s]; a valid plan from a cached map takes well under 10 s.
ANSWER_TIMEOUT = 120.0
#: The valid plan requests (objective, planner, h1, h2, budget) on tubular-inner; the third
#: is the huge budget of D1 (answered as the unbudgeted problem).
VALID = {"paper": ("mu1", "paper", 5, 0.1, -1),
         "exact": ("mu1", "exact", 5, 0.05, -1),
         "huge_budget": ("mu1", "exact", 5, 0.05, 2 ** 31 - 1)}
#: Many objects (D2): ten times the limit of rcdpr.admission.MAX_OBJECTS.
N_OBJECTS = 100_000
#: Triangles of the large ROS mesh (D10: a 1 M-triangle shape_msgs/Mesh); its last triangle
#: indexes a vertex that does not exist, so the node must read the whole message to refuse it.
N_TRIANGLES = 1_000_000
#: Via points of the large path (D4): 5,000 disjoint segments, 10,000 odd-degree via points.
N_VIA_POINTS = 10_000
#: The kinds of 10 MB messages (each ~100-200 MB once rclpy has deserialized it in a node): a
#: client sends each of them in its first pass over the kinds only, so that the 60 s stay about
#: the mix and their rate does not grow with a faster machine.
HEAVY = {"many_objects", "map_many_objects", "mesh_1m", "map_mesh_1m"}


def _tiny_spacing():
    msg = small_problem(name="tiny-spacing")
    msg.n_points, msg.spacing = 0, 1e-9                      # D2: 17 GB and rising before
    return msg


def _many_objects():
    msg = small_problem(name="many-objects")
    msg.environment = [msg.environment[0]] * N_OBJECTS       # D2: 8 GB in the node before
    return msg


def _mesh_1m():
    from rcdpr_msgs.msg import EnvironmentObject
    from shape_msgs.msg import MeshTriangle
    msg = small_problem(name="mesh-1m")
    obj = EnvironmentObject(kind=EnvironmentObject.KIND_MESH, name="big-mesh")
    obj.mesh.vertices = [Point(x=0.0, y=0.0, z=0.0), Point(x=0.1, y=0.0, z=0.0),
                         Point(x=0.0, y=0.1, z=0.0)]
    # one triangle object repeated: serialized 1 M times, built once (the client stays small)
    obj.mesh.triangles = [MeshTriangle(vertex_indices=[0, 1, 2])] * (N_TRIANGLES - 1) \
        + [MeshTriangle(vertex_indices=[0, 1, 3])]
    obj.pose.position.x, obj.pose.position.z = 1.5, 0.3
    msg.environment = [obj]
    return msg


def _via_points_10k():
    msg = small_problem(name="via-points-10k")
    msg.via_points = [Point(x=-1.0 + 2e-4 * (k // 2), y=0.2 * (k % 2), z=1.0)
                      for k in range(N_VIA_POINTS)]
    msg.segment_start = list(range(0, N_VIA_POINTS, 2))
    msg.segment_end = list(range(1, N_VIA_POINTS, 2))
    msg.start_via_point = -1
    return msg


def _plan_request(problem, objective="mu1", planner="paper", h1=5, h2=0.1, budget=-1,
                  timeout=600):
    req = PlanReconfiguration.Request(problem=problem, objective=objective, planner=planner,
                                      h1=h1, h2=h2, budget=budget, task_id="soak")
    req.timeout = Duration(sec=timeout)
    return req


def kinds(evil_yaml, data_dir):
    """``[(kind, node, message)]``: node ``plan`` (a request) or ``map`` (a goal).

    ``data_dir`` holds ``zip-mesh.yaml`` (a problem whose mesh file is a zip archive) and
    ``cables-100.yaml`` (a robot of 100 cables), written by the test.
    """
    out = [(name, "plan", _plan_request(case("tubular-inner"), *args))
           for name, args in VALID.items()]
    tiny, many = _tiny_spacing(), _many_objects()
    out += [("tiny_spacing", "plan", _plan_request(tiny)),
            ("many_objects", "plan", _plan_request(many)),
            ("outside_file", "plan", _plan_request(case(evil_yaml))),
            ("outside_abs", "plan", _plan_request(case("/etc/passwd"))),
            ("negative_timeout", "plan", _plan_request(case("tubular-inner"), timeout=-1)),
            ("map_tiny_spacing", "map", tiny),
            ("map_many_objects", "map", many),
            ("map_outside_file", "map", case(evil_yaml))]
    mesh, via = _mesh_1m(), _via_points_10k()
    zip_mesh, cables = case(f"{data_dir}/zip-mesh.yaml"), case(f"{data_dir}/cables-100.yaml")
    out += [("zip_mesh", "plan", _plan_request(zip_mesh)),
            ("mesh_1m", "plan", _plan_request(mesh)),
            ("cables_100", "plan", _plan_request(cables)),
            ("via_points_10k", "plan", _plan_request(via)),
            ("map_zip_mesh", "map", zip_mesh),
            ("map_mesh_1m", "map", mesh),
            ("map_cables_100", "map", cables),
            ("map_via_points_10k", "map", via)]
    return out


def _ask(client, node, msg):
    """``(error_code, error_msg, digest)`` of one request or goal; TimeoutError if unanswered."""
    if node == "plan":
        fut = client.plan_client.call_async(msg)
        try:
            resp = client.wait(fut, ANSWER_TIMEOUT)
        except TimeoutError:
            client.plan_client.remove_pending_request(fut)
            raise
        return resp.error_code, resp.error_msg, \
            plan_digest(resp.plan) if resp.error_code == 0 else None
    handle = client.send_map_goal(msg, timeout=ANSWER_TIMEOUT)
    _status, result = client.map_result(handle, ANSWER_TIMEOUT)
    return result.error_code, result.error_msg, result.map_id or None


def main():
    index, n_clients, seconds = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
    out, evil = Path(sys.argv[4]), sys.argv[5]
    client = RosClient(name=f"soak_client_{index}")
    todo = kinds(evil, str(Path(evil).parent))
    answers, unanswered = [], []
    try:
        client.warm_up()
        assert client.map_client.wait_for_server(timeout_sec=30.0), "no map action server"
        end = time.monotonic() + seconds
        share = -(-len(todo) // n_clients)
        k = index * share
        while time.monotonic() < end or k < (index + 1) * share:
            kind, node, msg = todo[k % len(todo)]
            k += 1
            if kind in HEAVY and k > index * share + len(todo):
                continue
            t0 = time.monotonic()
            try:
                code, text, digest = _ask(client, node, msg)
            except TimeoutError as exc:
                unanswered.append([kind, str(exc), time.monotonic() - t0])
                continue
            answers.append([kind, int(code), text, digest, time.monotonic() - t0])
    finally:
        out.write_text(json.dumps({"answers": answers, "unanswered": unanswered}))
        client.close()
    print(f"soak client {index}: {len(answers)} answered, {len(unanswered)} unanswered",
          flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
