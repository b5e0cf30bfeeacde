"""Feasibility node across processes: map action with feedback, cancel, queue/BUSY, cache, safety.

The node runs in its own process (loopback, this run's domain id); the test process is the
action client. Maps are checked against ``rcdpr.mapping.engine.compute_map`` run here on the same
problem (independent of the node and of the message conversions).
"""

import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_array_equal

sys.path.insert(0, str(Path(__file__).parent / "peers"))
from clientlib import case, small_problem  # noqa: E402

from action_msgs.msg import GoalStatus  # noqa: E402
from rcdpr_msgs.action import ComputeFeasibilityMap  # noqa: E402

pytestmark = pytest.mark.ros
R = ComputeFeasibilityMap.Result
F = ComputeFeasibilityMap.Feedback


def start_node(procs, tmp_path, name="feas", **params):
    params.setdefault("cache_dir", str(tmp_path / "cache"))
    params.setdefault("robot_file", "tubular-inner")
    params.setdefault("chunk_size", 30)
    params.setdefault("workers", 1)
    args = []
    for k, v in params.items():
        args += ["-p", f"{k}:={v}"]
    procs.python(name, "-m", "rcdpr_feasibility.feasibility_node", "--ros-args", *args)
    procs.wait_for_log(name, "feasibility_node ready")


def core_map(msg, cache):
    """The map of a ProblemDescription computed here by the core (cache hit when the node did)."""
    from rcdpr.mapping.engine import compute_map
    from rcdpr.app.requests import load_robot_description
    from rcdpr.mapping.store import MapStore
    from rcdpr_ros.problems import problem_from_msg
    problem = problem_from_msg(msg, load_robot_description("tubular-inner"))
    return compute_map(problem, store=MapStore(cache), workers=1)


def test_map_with_feedback_cache_and_transfer(procs, client, tmp_path):
    start_node(procs, tmp_path)
    msg = small_problem(n_points=60)
    feedback = []
    status, res = client.map_result(client.send_map_goal(msg, feedback, return_map=True))
    assert status == GoalStatus.STATUS_SUCCEEDED, res.error_msg
    assert res.error_code == R.NONE and len(res.map_id) == 64
    s = res.summary
    assert (s.n_configs, s.n_points, s.map_id, s.from_cache) == (810, 60, res.map_id, False)
    assert (tmp_path / "cache" / f"{res.map_id}.h5").is_file()
    # progress: several engine reports, non-decreasing, ending at 1
    fr = [f.fraction_done for _, f in feedback if f.state == F.STATE_COMPUTING]
    assert len([x for x in fr if 0 < x < 1]) >= 3, fr
    assert fr == sorted(fr) and fr[-1] == 1.0
    # the node's map equals the core's (the core loads the node's file: same key, same arrays)
    fmap = core_map(msg, tmp_path / "cache")
    assert fmap.key == res.map_id
    assert s.feasible_fraction == fmap.feasible.mean()
    assert s.n_configs_covering_all == int(fmap.feasible.all(axis=1).sum())
    assert s.n_wrench_infeasible == int(np.count_nonzero(fmap.failed & 1))
    from rcdpr_ros.maps import map_from_data_msg
    sent = map_from_data_msg(res.map)
    for name in ("feasible", "capacity_margin", "tension_norm", "position_error", "failed"):
        assert_array_equal(getattr(sent, name), getattr(fmap, name))
    # second request: from the cache
    status, res2 = client.map_result(client.send_map_goal(msg))
    assert res2.map_id == res.map_id and res2.summary.from_cache
    assert len(res2.map.feasible) == 0          # arrays only on request


def test_cancel_mid_map_leaves_no_partial_map(procs, client, tmp_path):
    start_node(procs, tmp_path, chunk_size=15)
    feedback = []
    handle = client.send_map_goal(small_problem(n_points=240, name="big"), feedback)
    import time
    deadline = time.monotonic() + 60
    while not any(0 < f.fraction_done < 0.5 for _, f in feedback):
        assert time.monotonic() < deadline, "no progress feedback"
        time.sleep(0.05)
    client.wait(handle.cancel_goal_async(), 10)
    status, res = client.map_result(handle)
    assert status == GoalStatus.STATUS_CANCELED
    assert res.error_code == R.CANCELLED and res.map_id == ""
    cache = tmp_path / "cache"
    assert not list(cache.glob("*.h5")) and not list(cache.glob("*.work")), list(cache.iterdir())
    # still serving
    status, res = client.map_result(client.send_map_goal(small_problem(n_points=20)))
    assert status == GoalStatus.STATUS_SUCCEEDED and res.error_code == R.NONE


def test_concurrent_goals_are_queued_or_busy_never_interleaved(procs, client, tmp_path):
    start_node(procs, tmp_path, max_queued_goals=1, chunk_size=15)
    msgs = [small_problem(n_points=400, name=f"g{k}", x=0.2 * k) for k in range(3)]
    fbs = [[], [], []]
    # three goals at once: one computes, one waits (QUEUED), the third finds the queue full
    handles = [client.send_map_goal(m, fb) for m, fb in zip(msgs, fbs)]
    results = [client.map_result(h) for h in handles]
    busy = [k for k, (st, r) in enumerate(results) if r.error_code == R.BUSY]
    done = [k for k, (st, r) in enumerate(results) if r.error_code == R.NONE]
    assert len(busy) == 1 and len(done) == 2, [(st, r.error_msg) for st, r in results]
    assert results[busy[0]][0] == GoalStatus.STATUS_ABORTED
    assert "retry" in results[busy[0]][1].error_msg
    assert any(f.state == F.STATE_QUEUED for k in done for _, f in fbs[k])
    spans = sorted((min(t for t, f in fbs[k] if f.state == F.STATE_COMPUTING),
                    max(t for t, f in fbs[k] if f.state == F.STATE_COMPUTING)) for k in done)
    assert spans[0][1] < spans[1][0], spans                 # never interleaved
    for k in done:
        assert core_map(msgs[k], tmp_path / "cache").key == results[k][1].map_id


def test_bad_goals_answered_and_path_traversal_refused(procs, client, tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    (tmp_path / "secret.yaml").write_text("name: x\n")
    start_node(procs, tmp_path, data_dirs=f"[{data}]")
    nan = small_problem()
    nan.via_points[1].y = float("nan")
    empty = small_problem()
    empty.segment_start, empty.segment_end = [], []
    out_of_range = small_problem()
    out_of_range.segment_end = [1, 7]
    cone = small_problem()
    cone.environment[0].primitive.type = cone.environment[0].primitive.CONE
    cases = [(case("no-such-case"), R.UNKNOWN_CASE),
             (case("../secret.yaml"), R.FILE_NOT_ALLOWED),
             (case(str(tmp_path / "secret.yaml")), R.FILE_NOT_ALLOWED),
             (case("/etc/passwd"), R.FILE_NOT_ALLOWED),
             (nan, R.INVALID_PROBLEM), (empty, R.INVALID_PROBLEM),
             (out_of_range, R.INVALID_PROBLEM), (cone, R.INVALID_PROBLEM)]
    for msg, code in cases:
        status, res = client.map_result(client.send_map_goal(msg), timeout=30)
        assert status == GoalStatus.STATUS_ABORTED, msg
        assert res.error_code == code, (msg.case_name, res.error_msg)
        assert res.error_msg
    status, res = client.map_result(client.send_map_goal(small_problem(n_points=20)))
    assert status == GoalStatus.STATUS_SUCCEEDED


def test_restarted_node_serves_the_cached_map(procs, client, tmp_path):
    start_node(procs, tmp_path)
    msg = small_problem(n_points=30)
    _, first = client.map_result(client.send_map_goal(msg))
    assert first.error_code == R.NONE and not first.summary.from_cache
    import signal
    assert procs.stop("feas", signal.SIGKILL) == -signal.SIGKILL       # killed, no clean-up
    start_node(procs, tmp_path, name="feas2")
    _, again = client.map_result(client.send_map_goal(msg))
    assert again.error_code == R.NONE and again.summary.from_cache
    assert again.map_id == first.map_id


def test_metrics_parameter_gives_the_core_settings_and_names_itself_when_bad():
    """Both nodes build their map settings with ``map_settings``: '' is the core default."""
    from rcdpr.errors import ProblemError
    from rcdpr.mapping.key import MapSettings
    from rcdpr_ros.maps import map_settings
    assert map_settings('') == MapSettings()
    assert map_settings('all') == MapSettings(metrics='all') != MapSettings()
    with pytest.raises(ProblemError, match=r"^metrics: expected one of \['culled', 'all'\]|"
                                           r"^metrics: expected one of \['all', 'culled'\]"):
        map_settings('some')


def test_map_data_round_trip_over_the_map_fields_and_the_error_code_table():
    """map_to_data_msg / map_from_data_msg carry every FeasibilityMap.FIELDS array exactly."""
    from rcdpr.errors import Cancelled, MapStoreError, PlanningError, ProblemError
    from rcdpr.errors import UnknownCaseError
    from rcdpr.app.requests import FileNotAllowedError
    from rcdpr.mapping.fmap import FeasibilityMap
    from rcdpr_feasibility.conversions import error_code_of
    from rcdpr_ros.errors import error_message_of
    from rcdpr_ros.maps import map_from_data_msg, map_to_data_msg
    rng = np.random.default_rng(1)
    f = rng.random((3, 5)) < 0.6
    fm = FeasibilityMap(f, np.where(f, rng.normal(size=f.shape), -np.inf),
                        np.where(f, rng.random(f.shape), np.nan), rng.random(f.shape) * 1e-3,
                        rng.integers(0, 16, f.shape).astype(np.uint8), key="e" * 64)
    back = map_from_data_msg(map_to_data_msg(fm))
    assert back.key == fm.key and back.meta["transferred"]
    for name, dtype in FeasibilityMap.FIELDS.items():
        got = getattr(back, name)
        assert got.dtype == dtype, name
        assert_array_equal(got, getattr(fm, name))
    msg = map_to_data_msg(fm)
    msg.tension_norm = msg.tension_norm[:-1]
    with pytest.raises(MapStoreError, match="tension_norm has 14 values, expected 15"):
        map_from_data_msg(msg)
    assert map_from_data_msg(type(msg)()) is None
    for exc, code in ((FileNotAllowedError("case", "x"), R.FILE_NOT_ALLOWED),
                      (UnknownCaseError("case", "x"), R.UNKNOWN_CASE),
                      (ProblemError("path", "x"), R.INVALID_PROBLEM),
                      (Cancelled("x"), R.CANCELLED), (MapStoreError("x"), R.COMPUTE_FAILED),
                      (PlanningError("x"), R.UNKNOWN), (KeyError("x"), R.UNKNOWN)):
        assert error_code_of(exc) == code, exc
    assert error_code_of(KeyError("x"), R.COMPUTE_FAILED) == R.COMPUTE_FAILED
    # never the text of a Python exception (it may quote a request or a path): its type only
    assert error_message_of(KeyError("/home/x/secret")) == \
        "internal error (KeyError); details in the node's log"
    assert error_message_of(ProblemError("h2", "bad")) == "h2: bad"
    assert error_message_of(ProblemError("h2", "a\nb  c")) == "h2: a b c"       # one line
