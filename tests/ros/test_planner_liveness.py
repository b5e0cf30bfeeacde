"""The planner node when the feasibility node dies, and when it is stopped.

* kill test: the feasibility node SIGKILLed while 5 plan requests wait for its map -- every
  request is answered with FEASIBILITY_UNAVAILABLE within 5 s (the heartbeat stops; DDS alone
  would take its 20 s lease); after a restart the same requests are planned;
* SIGINT stops the planner within 2 s while a request waits for a feasibility node that is not
  there (before: still alive 4 min 20 s later);
* a request timeout < 0 is INVALID_PARAMETER at once (before: 3 goals in 0.01 s and "did not
  answer (3 attempts)").
"""

import signal
import time

import pytest
from test_planner_node import INNER_ARGS, start_feasibility, start_planner  # puts peers on path

from builtin_interfaces.msg import Duration  # noqa: E402
from clientlib import case  # noqa: E402
from rcdpr_msgs.srv import PlanReconfiguration  # noqa: E402

pytestmark = pytest.mark.ros
E = PlanReconfiguration.Response


def _request(**fields):
    req = PlanReconfiguration.Request(problem=case("tubular-inner"), budget=-1, **fields)
    req.timeout = Duration(sec=600)
    return req


def _send(client, n):
    """Send ``n`` requests at once; [(future, answered-at list)]."""
    out = []
    for k in range(n):
        fut = client.plan_client.call_async(_request(task_id=f"t{k}", **INNER_ARGS[0]))
        stamp = []
        fut.add_done_callback(lambda _f, stamp=stamp: stamp.append(time.monotonic()))
        out.append((fut, stamp))
    return out


def test_killed_feasibility_node_fails_every_waiting_request_within_5_s_then_recovers(
        procs, client, tmp_path):
    feas_cache = tmp_path / "feas-cache"                      # the map must be computed
    start_feasibility(procs, feas_cache)
    start_planner(procs, tmp_path / "planner-cache", client=client)
    sent = _send(client, 5)
    procs.wait_for_log("planner", "requesting map", timeout=60.0)
    time.sleep(0.5)                                           # the goal reaches the server
    assert not any(f.done() for f, _ in sent), [f.result().error_msg for f, _ in sent
                                                if f.done()]
    t_kill = time.monotonic()
    procs.stop("feas", signal.SIGKILL)
    for fut, stamp in sent:
        resp = client.wait(fut, 30.0)
        assert resp.error_code == E.FEASIBILITY_UNAVAILABLE, (resp.error_code, resp.error_msg)
        assert "signs of life" in resp.error_msg
        assert stamp[0] - t_kill < 5.0, stamp[0] - t_kill
    print(f"\n5 waiting requests answered {max(s[0] for _, s in sent) - t_kill:.2f} s after "
          "the SIGKILL")
    # the node is back: the same requests are planned (the goal is sent again)
    start_feasibility(procs, feas_cache, name="feas2")
    again = _send(client, 5)
    answers = [client.wait(f, 600.0) for f, _ in again]
    assert all(r.error_code == E.NONE for r in answers), [r.error_msg for r in answers]
    assert len({tuple(r.plan.point_configuration) for r in answers}) == 1


def test_sigint_stops_a_planner_waiting_for_a_missing_feasibility_node_within_2_s(
        procs, client, tmp_path):
    start_planner(procs, tmp_path / "planner-cache", client=client, server_timeout=600.0)
    # a negative timeout is invalid, answered at once without any goal
    req = _request(**INNER_ARGS[0])
    req.timeout = Duration(sec=-1)
    resp = client.wait(client.plan_client.call_async(req), 30.0)
    assert resp.error_code == E.INVALID_PARAMETER and "timeout" in resp.error_msg, \
        resp.error_msg
    fut = client.plan_client.call_async(_request(**INNER_ARGS[0]))
    with pytest.raises(TimeoutError):                         # it waits for the node
        client.wait(fut, 1.5)
    proc = dict(procs.procs)["planner"]
    t0 = time.monotonic()
    procs.stop("planner", signal.SIGINT, timeout=30.0)
    took = time.monotonic() - t0
    assert proc.returncode is not None and took < 2.0, (took, procs.log("planner")[-2000:])
    print(f"\nplanner stopped {took:.2f} s after SIGINT")


def test_sigint_stops_a_feasibility_node_computing_a_map_within_2_s(procs, client, tmp_path):
    from rcdpr_msgs.action import ComputeFeasibilityMap
    start_feasibility(procs, tmp_path / "feas-cache")         # default chunk size and workers
    feedback = []
    client.send_map_goal(case("tubular-inner"), feedback)
    client.send_map_goal(case("tubular-outer"))               # queued behind it
    computing = ComputeFeasibilityMap.Feedback.STATE_COMPUTING
    deadline = time.monotonic() + 60.0
    while not any(f.state == computing for _, f in feedback):
        assert time.monotonic() < deadline, "the map computation never started"
        time.sleep(0.05)
    proc = dict(procs.procs)["feas"]
    t0 = time.monotonic()
    procs.stop("feas", signal.SIGINT, timeout=30.0)
    took = time.monotonic() - t0
    assert proc.returncode is not None and took < 2.0, (took, procs.log("feas")[-2000:])
    print(f"\nfeasibility node stopped {took:.2f} s after SIGINT (computing)")
