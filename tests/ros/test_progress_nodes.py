"""The nodes' side of admission: the feasibility node logs a map's measured time estimate
before it starts and refuses a map estimated above its ``time_limit`` parameter
(INVALID_PROBLEM naming the estimate and the limit), then goes on serving (its progress
feedback: test_feasibility_node.py).
"""

import pytest
from test_planner_node import start_feasibility

from clientlib import small_problem  # noqa: E402
from rcdpr_msgs.action import ComputeFeasibilityMap  # noqa: E402

pytestmark = pytest.mark.ros
R = ComputeFeasibilityMap.Result


def test_time_limit_refuses_with_the_estimate_then_serves_and_logs_progress(procs, client,
                                                                             tmp_path):
    start_feasibility(procs, tmp_path / "c1", time_limit=1e-6)
    _, res = client.map_result(client.send_map_goal(small_problem(n_points=10)), 300.0)
    assert res.error_code == R.INVALID_PROBLEM, (res.error_code, res.error_msg)
    msg = res.error_msg
    assert "is estimated at about" in msg and "time limit of 0.00 s" in msg, msg
    assert "raise time_limit" in msg and "us/pose measured" in msg and "\n" not in msg, msg
    log = procs.log("feas")
    assert "estimate: 810 configurations x 10 path points = 8,100 poses x " in log, log
    procs.stop("feas")
    start_feasibility(procs, tmp_path / "c2", name="feas2", chunk_size=20,
                      progress_log_period=0.1)
    _, res = client.map_result(client.send_map_goal(small_problem(n_points=60)), 300.0)
    assert res.error_code == R.NONE and res.map_id, res.error_msg
    log = procs.log("feas2")
    assert "estimate: 810 configurations x 60 path points = 48,600 poses x " in log and \
        "time limit 60 min" in log, log
