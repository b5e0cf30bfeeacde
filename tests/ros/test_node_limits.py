"""Both nodes' resource limits and the planner's liveness plumbing.

* ``memory_budget``: a request whose estimate is over a small budget is refused with its error
  code (planner: INVALID_PARAMETER for the exact planner's DP; feasibility node:
  INVALID_PROBLEM for the map) and the node goes on serving requests under the budget;
* deadlines: the planner's ``planner_timeout`` answers TIMEOUT naming the stage; the
  feasibility node's ``compute_timeout`` ends the goal with CANCELLED naming the deadline;
* the heartbeat cannot be starved: a planner with ``num_threads = 2`` and four requests
  waiting for a map that takes longer than ``liveness_timeout`` plans all four (before, the
  waiting requests held every executor thread, the heartbeat went unread and they all failed
  FEASIBILITY_UNAVAILABLE);
* a renamed action: the feasibility node in namespace ``/cell`` with ``action_name:=maps`` and
  the planner with ``feasibility_action:=/cell/maps`` agree on the action and on the heartbeat
  topic ``/cell/maps/heartbeat`` (before, the action name was fixed and the heartbeat topic
  was ``compute_feasibility_map/heartbeat`` whatever the planner was told; rcl does not remap
  action names, so ``-r`` could not rename it either).
"""

import time

import pytest
from test_planner_node import _args, INNER_ARGS, start_feasibility, start_planner

from builtin_interfaces.msg import Duration  # noqa: E402
from clientlib import case, small_problem  # noqa: E402
from rcdpr_msgs.action import ComputeFeasibilityMap  # noqa: E402
from rcdpr_msgs.srv import PlanReconfiguration  # noqa: E402

pytestmark = pytest.mark.ros
E, R = PlanReconfiguration.Response, ComputeFeasibilityMap.Result


@pytest.fixture(scope="module")
def inner_cache(tmp_path_factory):
    """A cache directory holding the tubular-inner map (computed once, in-process)."""
    from rcdpr.mapping.engine import compute_map
    from rcdpr.mapping.store import MapStore
    from rcdpr.model import load_problem
    cache = tmp_path_factory.mktemp("inner-cache")
    compute_map(load_problem("tubular-inner"), store=MapStore(cache), workers=1)
    return cache


def _plan(client, timeout=120.0, **fields):
    return client.plan(problem=case("tubular-inner"), timeout=timeout, **fields)


def test_planner_memory_budget_refuses_then_keeps_serving_and_planner_deadline(
        procs, client, tmp_path, inner_cache):
    start_feasibility(procs, inner_cache)
    # 16 MiB: Step VII (~10 MiB on this map) fits, the exact planner's 54 DP layers (~100 MiB)
    # do not
    start_planner(procs, tmp_path / "p1", client=client, memory_budget=16 * 2 ** 20)
    resp = _plan(client, budget=50, **INNER_ARGS[1])
    assert resp.error_code == E.INVALID_PARAMETER, (resp.error_code, resp.error_msg)
    assert "budget: the exact planner" in resp.error_msg and "16.0 MiB" in resp.error_msg \
        and "memory_budget parameter" in resp.error_msg, resp.error_msg
    for _ in range(2):                                               # still serving
        resp = _plan(client, **INNER_ARGS[0])
        assert resp.error_code == E.NONE, resp.error_msg
    procs.stop("planner")
    start_planner(procs, tmp_path / "p2", name="planner2", client=client,
                  planner_timeout=1e-6)
    resp = _plan(client, **INNER_ARGS[1])
    assert resp.error_code == E.TIMEOUT, (resp.error_code, resp.error_msg)
    assert "exact planner" in resp.error_msg and "planner_timeout" in resp.error_msg


def test_feasibility_memory_budget_refuses_then_keeps_serving_and_compute_deadline(
        procs, client, tmp_path):
    start_feasibility(procs, tmp_path / "f1", memory_budget=4 * 2 ** 20)      # 4 MiB
    _, res = client.map_result(client.send_map_goal(case("tubular-inner")))
    assert res.error_code == R.INVALID_PROBLEM, (res.error_code, res.error_msg)
    assert "feasibility map (810 configurations x 500" in res.error_msg and \
        "4.0 MiB" in res.error_msg, res.error_msg
    _, res = client.map_result(client.send_map_goal(small_problem(n_points=10)), 300.0)
    assert res.error_code == R.NONE and res.map_id, res.error_msg
    procs.stop("feas")
    start_feasibility(procs, tmp_path / "f2", name="feas2", compute_timeout=1e-3,
                      chunk_size=1)
    _, res = client.map_result(client.send_map_goal(small_problem(n_points=20)), 300.0)
    assert res.error_code == R.CANCELLED, (res.error_code, res.error_msg)
    assert "feasibility map computation" in res.error_msg and "compute_timeout" in \
        res.error_msg, res.error_msg


def test_more_waiting_requests_than_threads_do_not_starve_the_heartbeat(procs, client,
                                                                        tmp_path):
    # the map takes ~2 s on an idle machine: longer than 1 s without a heartbeat is "dead"
    start_feasibility(procs, tmp_path / "fresh", heartbeat_period=0.2)
    start_planner(procs, tmp_path / "p", client=client, num_threads=2, liveness_timeout=1.0)
    futs = []
    for k in range(4):
        req = PlanReconfiguration.Request(problem=case("tubular-inner"), budget=-1,
                                          task_id=f"t{k}", **INNER_ARGS[0])
        req.timeout = Duration(sec=600)
        futs.append(client.plan_client.call_async(req))
    t0 = time.monotonic()
    answers = [client.wait(f, 600.0) for f in futs]
    took = time.monotonic() - t0
    assert all(a.error_code == E.NONE for a in answers), [a.error_msg for a in answers]
    assert took > 1.0, took                                  # longer than liveness_timeout
    print(f"\n4 requests on 2 threads planned after {took:.1f} s (liveness_timeout 1 s)")


def test_a_renamed_action_in_a_namespace_keeps_the_heartbeat_topics_equal(procs, client,
                                                                          tmp_path, inner_cache):
    procs.python("feas", "-m", "rcdpr_feasibility.feasibility_node", "--ros-args",
                 "-r", "__ns:=/cell", *_args({"cache_dir": inner_cache, "action_name": "maps",
                                               "robot_description": "tubular-inner"}))
    procs.wait_for_log("feas", "feasibility_node ready")
    start_planner(procs, tmp_path / "p", client=client, feasibility_action="/cell/maps",
                  server_timeout=10.0)
    resp = _plan(client, **INNER_ARGS[0])
    assert resp.error_code == E.NONE, (resp.error_code, resp.error_msg)
    assert not resp.map_from_cache                           # fetched through /cell/maps
