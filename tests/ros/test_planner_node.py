"""Planner node across processes: PlanReconfiguration round trips equal to ``rcdpr.planning``.

The feasibility node and the planner node run in their own processes (loopback, this run's
domain id) with *separate* cache directories, as on two machines: the planner gets missing maps
through the ComputeFeasibilityMap action (arrays in the result). The feasibility node's cache is
shared by the tests of this module, so the tubular-inner map (810 x 500) is computed once.
Expected plans are computed here by ``rcdpr.planning.plan`` on the map the core loads itself.
"""

import json
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from rcdpr.planning.costs import REPORTED_COSTS, reported_costs

PEERS = Path(__file__).parent / "peers"
sys.path.insert(0, str(PEERS))
from clientlib import case, plan_digest, small_problem  # noqa: E402

from rcdpr_msgs.srv import PlanReconfiguration  # noqa: E402
from rosutil import assert_parameters_described  # noqa: E402

pytestmark = pytest.mark.ros
E = PlanReconfiguration.Response
#: planner arguments that have a plan on tubular-inner (Step VII defaults leave points uncovered)
INNER_ARGS = [dict(objective="mu1", planner="paper", h1=5, h2=0.1),
              dict(objective="mu1", planner="exact", h1=5, h2=0.05)]


@pytest.fixture(scope="module")
def feas_cache(tmp_path_factory):
    return tmp_path_factory.mktemp("feasibility-cache")


def _args(params):
    out = []
    for k, v in params.items():
        out += ["-p", f"{k}:={v}"]
    return out


def start_feasibility(procs, cache, name="feas", **params):
    params = {"cache_dir": cache, "robot_file": "tubular-inner", **params}
    procs.python(name, "-m", "rcdpr_feasibility.feasibility_node", "--ros-args",
                 *_args(params))
    procs.wait_for_log(name, "feasibility_node ready")


def start_planner(procs, cache, name="planner", client=None, **params):
    params = {"cache_dir": cache, "robot_file": "tubular-inner", **params}
    procs.python(name, "-m", "rcdpr_planner.planner_node", "--ros-args", *_args(params))
    procs.wait_for_log(name, "planner_node ready")
    if client is not None:
        client.warm_up()          # a new server: redo the request/response matching


def core_plan(problem, cache, objective, planner, h1, h2, budget=None, budget_kind="changes"):
    from rcdpr.mapping.engine import compute_map
    from rcdpr.mapping.store import MapStore
    from rcdpr.planning import plan
    from rcdpr.planning.settings import PlanSettings
    fmap = compute_map(problem, store=MapStore(cache), workers=1)
    return fmap, plan(fmap, problem.configurations(),
                      PlanSettings(objective, planner, h1=h1, h2=h2, budget=budget,
                                   budget_kind=budget_kind))


def assert_same_plan(msg, core, fmap_key, path, case_name="tubular-inner"):
    assert msg.map_id == fmap_key
    assert list(msg.point_configuration) == [int(a) for a in core.assignment]
    assert [(s.first_point, s.last_point, s.configuration.index) for s in msg.steps] == \
        [(s.first, s.last, s.config) for s in core.steps]
    assert [len(s.changes) for s in msg.steps] == [len(s.changes) for s in core.steps]
    for name, b in reported_costs(core.costs).items():        # the message's names and units
        if name.startswith("mu"):
            a = getattr(msg, name)
            assert (np.isnan(a) and np.isnan(b)) or a == b, (name, a, b)
    assert msg.n_reconfigurations == core.costs["n_reconfigurations"]
    assert msg.objective == core.objective and msg.planner == core.planner
    pos = np.array([[p.position.x, p.position.y, p.position.z] for p in msg.path_poses])
    np.testing.assert_array_equal(pos, path.positions)
    # exit points of the steps and of their changes, against the configuration set
    from rcdpr.model import load_problem
    cs = load_problem(case_name).configurations()
    for s in msg.steps[:3]:
        ep = np.array([[e.position.x, e.position.y, e.position.z]
                       for e in s.configuration.exit_points])
        np.testing.assert_array_equal(ep, cs.exit_points([s.configuration.index])[0])


def test_inner_round_trip_equals_core_and_cached_plan_is_fast(procs, client, tmp_path,
                                                               feas_cache):
    from rcdpr.model import load_problem
    start_feasibility(procs, feas_cache)
    start_planner(procs, tmp_path / "planner-cache")
    problem = load_problem("tubular-inner")
    path = problem.discretized_path()
    first = None
    for args in INNER_ARGS:
        t0 = time.perf_counter()
        resp = client.plan(problem=case("tubular-inner"), task_id="t1", timeout=600.0, **args)
        print(f"\n{args}: round trip {time.perf_counter() - t0:.3f} s "
              f"(map_from_cache={resp.map_from_cache})")
        assert resp.error_code == E.NONE, resp.error_msg
        first = resp if first is None else first
        fmap, expected = core_plan(problem, feas_cache, **args)
        assert_same_plan(resp.plan, expected, fmap.key, path)
        assert resp.plan.task_id == "t1" and resp.plan.header.frame_id == "base"
    assert not first.map_from_cache                     # fetched through the action
    assert (tmp_path / "planner-cache" / f"{fmap.key}.h5").is_file()
    # timings of plans from the cached map (memory), a new and a memoized objective
    t0 = time.perf_counter()
    resp = client.plan(problem=case("tubular-inner"), objective="mu4", planner="exact", h1=5,
                       h2=0.05)
    fresh = time.perf_counter() - t0
    assert resp.error_code == E.NONE and resp.map_from_cache, resp.error_msg
    t0 = time.perf_counter()
    resp = client.plan(problem=case("tubular-inner"), **INNER_ARGS[0])
    memo = time.perf_counter() - t0
    assert resp.error_code == E.NONE and resp.map_from_cache
    print(f"\nplan from cached map, round trip: new objective {fresh:.3f} s, repeated {memo:.3f} s")
    # by map id
    resp = client.plan(map_id=fmap.key, **INNER_ARGS[0])
    assert resp.error_code == E.NONE, resp.error_msg
    assert plan_digest(resp.plan) == plan_digest(first.plan)


def test_segment_orientations_and_pose_error_limits_travel_in_the_message():
    """ProblemDescription.segment_orientation / position_error_max / orientation_error_max: a
    problem -> message -> problem round trip keeps the per-point rotations and the limits."""
    from scipy.spatial.transform import Rotation

    from rcdpr.app.requests import build_problem, load_robot_description
    from rcdpr_ros.problems import problem_from_msg, problem_to_msg
    robot = load_robot_description("tubular-inner")
    q = Rotation.from_euler("xyz", [0.0, 0.1, -0.2]).as_quat().tolist()
    req = {"via_points": [[0.0, -1.0, 1.0], [0.0, 1.0, 1.0], [0.5, 1.0, 1.5]],
           "segments": [[0, 1], [1, 2]], "n_points": 30, "segment_orientations": [q, None],
           "position_error_max": [0.003], "orientation_error_max": [0.01, 0.02, 0.03],
           "environment": [{"kind": "sphere", "dimensions": [0.1], "position": [1.0, 0.0, 0.5]}]}
    problem = build_problem(req, robot)
    msg = problem_to_msg(problem)
    assert len(msg.segment_orientation) == 2 and msg.segment_orientation[1].w == 0.0
    assert list(msg.position_error_max) == [0.003] * 3
    back = problem_from_msg(msg, robot)
    np.testing.assert_allclose(back.discretized_path().rotations,
                               problem.discretized_path().rotations, atol=1e-12)
    np.testing.assert_allclose(back.task.orientation_error_max, [0.01, 0.02, 0.03])
    assert not np.allclose(problem.discretized_path().rotations[0], np.eye(3))   # overridden


def test_message_counts_are_refused_before_any_element_is_converted(monkeypatch):
    """100,000 objects are refused by their count, naming the field, without
    converting a single object (the conversion of each object is never called)."""
    from rcdpr import admission
    from rcdpr_ros import problems as conv
    from rcdpr_msgs.msg import EnvironmentObject

    calls = []
    monkeypatch.setattr(conv, "environment_object_from_msg", lambda *a: calls.append(a))
    msg = small_problem(n_points=25)
    msg.environment = [EnvironmentObject() for _ in range(admission.MAX_OBJECTS + 1)]
    with pytest.raises(admission.AdmissionError) as info:
        conv.request_from_msg(msg)
    assert info.value.field == "environment" and "10,001 objects" in str(info.value)
    assert calls == []
    msg = small_problem(n_points=25)
    msg.segment_start = [0] * (admission.MAX_SEGMENTS + 1)
    with pytest.raises(admission.AdmissionError, match="segment_start"):
        conv.request_from_msg(msg)


def test_uncached_ros_terms_problem_goes_through_the_action(procs, client, tmp_path,
                                                            feas_cache):
    from rcdpr.app.requests import load_robot_description
    from rcdpr_ros.problems import problem_from_msg
    start_feasibility(procs, feas_cache)
    start_planner(procs, tmp_path / "planner-cache", fetch_map=False)   # no arrays in the result
    msg = small_problem(n_points=25, name="small-plan")
    resp = client.plan(problem=msg, objective="lex:mu1,mu4", planner="exact")
    # without fetch_map and without a shared cache the planner cannot get the arrays
    assert resp.error_code == E.MAP_FAILED and "fetch_map" in resp.error_msg
    procs.stop("planner")
    start_planner(procs, feas_cache, name="planner2", client=client,
                  fetch_map=False)                                     # shared cache dir
    resp = client.plan(problem=msg, objective="lex:mu1,mu4", planner="exact")
    assert resp.error_code == E.NONE, resp.error_msg
    problem = problem_from_msg(msg, load_robot_description("tubular-inner"))
    fmap, expected = core_plan(problem, feas_cache, "lex:mu1,mu4", "exact", 20, 0.25)
    assert list(resp.plan.point_configuration) == [int(a) for a in expected.assignment]
    assert resp.plan.map_id == fmap.key
    np.testing.assert_array_equal(
        [[p.position.x, p.position.y, p.position.z] for p in resp.plan.path_poses],
        problem.discretized_path().positions)


def test_bad_requests_answered_and_node_keeps_serving(procs, client, tmp_path, feas_cache):
    data = tmp_path / "data"
    data.mkdir()
    start_feasibility(procs, feas_cache)
    start_planner(procs, tmp_path / "planner-cache", data_dirs=f"[{data}]")
    good = dict(problem=small_problem(n_points=25, name="small-plan"), objective="mu1")
    nan = small_problem(n_points=25)
    nan.via_points[0].z = float("nan")
    empty = small_problem(n_points=25)
    empty.segment_start, empty.segment_end = [], []
    oor = small_problem(n_points=25)
    oor.segment_start = [0, 9]
    mesh = small_problem(n_points=25)
    mesh.environment[0].kind = mesh.environment[0].KIND_MESH          # no triangles
    orient = small_problem(n_points=25)
    orient.segment_orientation = [orient.orientation]                 # 1 for 2 segments
    limits = small_problem(n_points=25)
    limits.position_error_max = [0.1, -0.1, 0.1]
    bad = [(dict(problem=case("no-such-case")), E.UNKNOWN_CASE),
           (dict(problem=case("../../etc/passwd")), E.FILE_NOT_ALLOWED),
           (dict(problem=case("/etc/hostname")), E.FILE_NOT_ALLOWED),
           (dict(problem=nan), E.INVALID_PROBLEM),
           (dict(problem=empty), E.INVALID_PROBLEM),
           (dict(problem=oor), E.INVALID_PROBLEM),
           (dict(problem=mesh), E.INVALID_PROBLEM),
           (dict(problem=orient), E.INVALID_PROBLEM),
           (dict(problem=limits), E.INVALID_PROBLEM),
           (dict(good, budget_kind="points"), E.INVALID_PARAMETER),
           (dict(good, h1=100), E.NO_PLAN),
           (dict(good, h2=1.5), E.INVALID_PARAMETER),
           (dict(good, h2=-0.1), E.INVALID_PARAMETER),
           (dict(good, objective="mu9"), E.INVALID_OBJECTIVE),
           (dict(good, objective="lex:mu2,mu1"), E.INVALID_OBJECTIVE),
           (dict(good, objective="weighted:mu1=-1"), E.INVALID_OBJECTIVE),
           (dict(good, planner="astar"), E.INVALID_PARAMETER),
           (dict(good, budget=-7), E.INVALID_PARAMETER),
           (dict(map_id="0" * 64), E.UNKNOWN_MAP)]
    # a default-constructed request plans with the documented defaults
    client.warm_up()
    raw = client.wait(client.plan_client.call_async(PlanReconfiguration.Request(
        problem=small_problem(n_points=25, name="small-plan"))), 120.0)
    assert raw.error_code == E.NONE, raw.error_msg
    assert (raw.plan.objective, raw.plan.planner, raw.plan.h1, raw.plan.h2, raw.plan.budget) == \
        ("mu1", "paper", 20, 0.25, -1)
    # GetConfiguration: bundled case, robot description (empty name), bad index, bad file
    from rcdpr.model import load_problem
    from rcdpr_msgs.srv import GetConfiguration
    cfg_client = client.node.create_client(GetConfiguration, "rcdpr/get_configuration")
    assert cfg_client.wait_for_service(timeout_sec=20.0)
    cs = load_problem("tubular-inner").configurations()
    for name in ("tubular-inner", ""):
        for _ in range(5):                                  # first response may be lost
            try:
                r = client.wait(cfg_client.call_async(GetConfiguration.Request(
                    case_name=name, index=7)), 3.0)
                break
            except TimeoutError:
                continue
        assert r.error_code == 0 and r.configuration.index == 7, r.error_msg
        np.testing.assert_array_equal([[e.position.x, e.position.y, e.position.z]
                                       for e in r.configuration.exit_points],
                                      cs.exit_points([7])[0])
        assert dict(zip(r.configuration.parameter_names, r.configuration.parameter_values)) \
            == cs.parameters(7)
    r = client.wait(cfg_client.call_async(GetConfiguration.Request(case_name="tubular-inner",
                                                                   index=810)), 10.0)
    assert r.error_code == GetConfiguration.Response.INDEX_OUT_OF_RANGE and "810" in r.error_msg
    r = client.wait(cfg_client.call_async(GetConfiguration.Request(case_name="/etc/passwd")),
                    10.0)
    assert r.error_code == GetConfiguration.Response.FILE_NOT_ALLOWED and "outside" in r.error_msg
    for fields, code in bad:
        resp = client.plan(**fields)
        assert resp.error_code == code, (fields, resp.error_code, resp.error_msg)
        assert resp.error_msg and len(resp.plan.steps) == 0
        # settings named as request fields, never CLI flags (the "more:" line is a command)
        said = resp.error_msg.split(" more: rcdpr ")[0]
        assert "--" not in said and "np." not in resp.error_msg, resp.error_msg
        if code == E.NO_PLAN:             # the cause, in the request's terms (h1 = 25 works)
            assert "removed by h1 = 100, h2 = 0.25" in said and "h1 = 25" in said, said
            assert resp.no_plan.suggested_h1 == 25 and list(resp.no_plan.threshold_points)
        ok = client.plan(**good)                           # still serving, correctly
        assert ok.error_code == E.NONE, ok.error_msg


def test_restarted_planner_serves_cached_map_without_feasibility_node(procs, client, tmp_path,
                                                                      feas_cache):
    start_feasibility(procs, feas_cache)
    start_planner(procs, tmp_path / "planner-cache")
    args = INNER_ARGS[1]
    before = client.plan(problem=case("tubular-inner"), timeout=600.0, **args)
    assert before.error_code == E.NONE, before.error_msg
    import signal
    procs.stop("feas", signal.SIGKILL)
    procs.stop("planner", signal.SIGKILL)                               # killed, not stopped
    start_planner(procs, tmp_path / "planner-cache", name="planner2", client=client,
                  server_timeout=1.0)
    after = client.plan(problem=case("tubular-inner"), **args)
    assert after.error_code == E.NONE and after.map_from_cache, after.error_msg
    assert plan_digest(after.plan) == plan_digest(before.plan)
    # a map it does not have now fails cleanly: the feasibility node is gone
    resp = client.plan(problem=small_problem(n_points=21, name="never-computed"))
    assert resp.error_code == E.FEASIBILITY_UNAVAILABLE, resp.error_msg


def test_twenty_concurrent_clients(procs, client, tmp_path, feas_cache):
    from rcdpr.model import load_problem
    start_feasibility(procs, feas_cache)
    start_planner(procs, tmp_path / "planner-cache")
    args = INNER_ARGS[0]
    problem = load_problem("tubular-inner")
    fields = json.dumps({"case_name": "tubular-inner", **{k: args[k] for k in ("objective", "h1",
                                                                               "h2")}})
    # 4 processes x 5 client nodes x 20 requests, all sent at once; the map is not yet in the
    # planner's cache, so the first requests also wait for the (shared) map goal
    for k in range(4):
        procs.python(f"clients{k}", str(PEERS / "plan_clients.py"), "5", "20", fields)
    answers = []
    for k in range(4):
        proc = dict(procs.procs)[f"clients{k}"]
        assert proc.wait(600) == 0, procs.log(f"clients{k}")
        line = [ln for ln in procs.log(f"clients{k}").splitlines() if ln.startswith("RESULT ")][-1]
        answers += json.loads(line[len("RESULT "):])["answers"]
    assert len(answers) == 400
    assert all(a[0] == E.NONE for a in answers), [a for a in answers if a[0] != E.NONE][:3]
    fmap, expected = core_plan(problem, feas_cache, **args)
    want = {"assignment": [int(a) for a in expected.assignment],
            "steps": [[s.first, s.last, s.config, len(s.changes)]
                      for s in expected.steps],
            "costs": [float(reported_costs(expected.costs)[name]) for name, *_ in REPORTED_COSTS],
            "n_poses": 500}
    assert all(a[2] == want for a in answers)
    lat = sorted(a[3] for a in answers)
    print(f"\n400 concurrent requests: median {lat[200]:.3f} s, max {lat[-1]:.3f} s")


def test_outer_round_trip_equals_core(procs, client, tmp_path, feas_cache):
    """tubular-outer: 14,400 configurations x 450 points (map ~15 s here, 168 MB transferred)."""
    from rcdpr.model import load_problem
    start_feasibility(procs, feas_cache)
    start_planner(procs, tmp_path / "planner-cache")
    # the Step VII defaults (h1 20, h2 0.25) leave path points uncovered on this case
    args = dict(objective="mu1", planner="exact", h1=10, h2=0.05)
    t0 = time.perf_counter()
    resp = client.plan(problem=case("tubular-outer"), timeout=1800.0, **args)
    first = time.perf_counter() - t0
    assert resp.error_code == E.NONE, resp.error_msg
    problem = load_problem("tubular-outer")
    fmap, expected = core_plan(problem, feas_cache, **args)
    assert_same_plan(resp.plan, expected, fmap.key, problem.discretized_path(), "tubular-outer")
    t0 = time.perf_counter()
    again = client.plan(problem=case("tubular-outer"), objective="lex:mu1,mu4", planner="exact",
                        h1=10, h2=0.05)
    fresh = time.perf_counter() - t0
    assert again.error_code == E.NONE and again.map_from_cache, again.error_msg
    print(f"\ntubular-outer: first plan (map computed + transferred) {first:.1f} s, "
          f"new objective on the cached map {fresh:.3f} s")


def test_request_settings_and_the_one_error_code_table():
    """settings_from_request (empty fields = PlanSettings defaults) and error_code_of."""
    import math

    from rcdpr.errors import MapStoreError, PlanningError, ProblemError, RcdprError
    from rcdpr.errors import UnknownCaseError
    from rcdpr.app.requests import FileNotAllowedError
    from rcdpr.app.planning import MapFetchError, MapTimeout, MapUnavailable
    from rcdpr.app.planning import UnknownMapError
    from rcdpr.planning.settings import DEFAULTS, SettingsError
    from rcdpr.planning.verify import PlanViolationError
    from rcdpr_msgs.srv import GetConfiguration
    from rcdpr_planner.conversions import error_code_of, settings_from_request
    from rcdpr_ros.errors import error_message_of
    R = PlanReconfiguration.Request
    assert settings_from_request(R()) == DEFAULTS                     # the .srv's defaults
    raw = R(objective="", planner="", h1=0, h2=math.nan, budget=-1)
    assert settings_from_request(raw) == DEFAULTS
    got = settings_from_request(R(objective="mu4", planner="exact", h1=3, h2=0.0, budget=2))
    assert (got.objective, got.planner, got.h1, got.h2, got.budget) == ("mu4", "exact", 3, 0.0, 2)
    assert got.budget_kind == DEFAULTS.budget_kind == "changes"
    got = settings_from_request(R(budget=3, budget_kind="reconfigurations"))
    assert (got.budget, got.budget_kind) == (3, "reconfigurations")
    for fields, field in (({"budget": -2}, "budget"), ({"h2": 1.5}, "h2"),
                          ({"budget_kind": "points"}, "budget_kind"),
                          ({"objective": "mu9"}, "objective"), ({"planner": "x"}, "planner")):
        with pytest.raises(SettingsError) as e:
            settings_from_request(R(**fields))
        assert e.value.field == field
    G = GetConfiguration.Response
    table = [(FileNotAllowedError("case", "x"), E.FILE_NOT_ALLOWED, G.FILE_NOT_ALLOWED),
             (UnknownCaseError("case", "x"), E.UNKNOWN_CASE, G.UNKNOWN_CASE),
             (SettingsError("objective", "x"), E.INVALID_OBJECTIVE, G.UNKNOWN),
             (SettingsError("cost", "x"), E.INVALID_OBJECTIVE, G.UNKNOWN),
             (SettingsError("h2", "x"), E.INVALID_PARAMETER, G.UNKNOWN),
             (ProblemError("path", "x"), E.INVALID_PROBLEM, G.INVALID_PROBLEM),
             (PlanViolationError("x"), E.PLAN_VIOLATION, G.UNKNOWN),
             (PlanningError("x"), E.NO_PLAN, G.UNKNOWN),
             (UnknownMapError("x"), E.UNKNOWN_MAP, G.UNKNOWN),
             (MapTimeout("x"), E.TIMEOUT, G.UNKNOWN),
             (MapUnavailable("x"), E.FEASIBILITY_UNAVAILABLE, G.UNKNOWN),
             (MapFetchError("x"), E.MAP_FAILED, G.UNKNOWN),
             (MapStoreError("x"), E.MAP_FAILED, G.UNKNOWN),
             (RcdprError("x"), E.UNKNOWN, G.UNKNOWN),
             (KeyError("x"), E.UNKNOWN, G.UNKNOWN)]
    for exc, plan_code, cfg_code in table:
        assert error_code_of(exc) == plan_code, exc
        assert error_code_of(exc, G) == cfg_code, exc
    assert error_message_of(PlanningError("no plan")) == "no plan"
    assert error_message_of(KeyError("k")) == "internal error (KeyError); details in the " \
        "node's log"
    # numpy reprs never reach a message; settings are named as request fields, not CLI flags
    from rcdpr.errors import setting
    assert error_message_of(ProblemError("x", f"got {np.float64(-3.5)!r}")) == "x: got -3.5"
    assert error_message_of(PlanningError(f"lower {setting('h1', 10)} or "
                                          f"{setting('planner', 'exact')}")) == \
        "lower h1 = 10 or planner = 'exact'"


def test_bringup_starts_both_nodes_from_one_yaml_and_stops_them(procs, client, tmp_path):
    import os
    import signal

    import yaml
    from rcdpr_planner.bringup import default_params_file, read_params
    packaged = read_params(default_params_file())
    assert {"feasibility_node", "planner_node", "rcdpr_executor"} <= set(packaged)
    params = packaged
    for node in ("feasibility_node", "planner_node"):
        params[node]["ros__parameters"].update(cache_dir=str(tmp_path / "cache"))
    params["feasibility_node"]["ros__parameters"]["workers"] = 1
    f = tmp_path / "rcdpr.yaml"
    f.write_text(yaml.safe_dump(params))
    procs.python("bringup", "-m", "rcdpr", "bringup", "--params", str(f), "--robot",
                 "tubular-inner", "--stop-timeout", "5")
    procs.wait_for_log("bringup", "feasibility_node ready")
    procs.wait_for_log("bringup", "planner_node ready")
    resp = client.plan(problem=small_problem(n_points=21, name="bringup"))
    assert resp.error_code == E.NONE, resp.error_msg
    pids = [int(line.split("pid ")[1].rstrip(")")) for line in procs.log("bringup").splitlines()
            if "started" in line and "pid" in line]
    assert len(pids) == 2
    assert procs.stop("bringup", signal.SIGINT) == 0
    for pid in pids:                                   # children are gone, not orphaned
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)
    log = procs.log("bringup")
    assert "feasibility_node exited with 0" in log and "planner_node exited with 0" in log


def test_namespaced_bringup_with_drivers_plans_a_budget_of_reconfigurations(procs, tmp_path,
                                                                         feas_cache,
                                                                         monkeypatch):
    """``rcdpr bringup --namespace cell1 --with-drivers``: every name under /cell1/rcdpr/, the
    five nodes up, and a budget of 3 *reconfigurations* requested over ROS gives the plan of
    ``rcdpr.planning.plan`` with the same settings (a budget of 3 exit-point changes another)."""
    import signal

    from clientlib import RosClient
    from rcdpr.model import load_problem
    inner = "tubular-inner"
    sets = {"feasibility_node": dict(cache_dir=feas_cache, robot_file=inner, workers=1),
            "planner_node": dict(cache_dir=feas_cache, robot_file=inner),
            "rcdpr_executor": dict(robot_file=inner, bag_dir=tmp_path / "bags"),
            "rcdpr_sim_winch_driver": dict(robot_file=inner)}
    over = [x for node, kv in sets.items() for k, v in kv.items()
            for x in ("-p", f"{node}.{k}={v}")]
    procs.python("bringup", "-m", "rcdpr", "bringup", "--namespace", "cell1", "--with-drivers",
                 *over, "--stop-timeout", "5")
    for line in ("feasibility_node ready", "planner_node ready", "executor ready",
                 "sim pulley driver ready", "sim winch driver ready"):
        procs.wait_for_log("bringup", line, timeout=120.0)
    for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE"):
        monkeypatch.setenv(k, procs.env[k])
    monkeypatch.delenv("ROS_LOCALHOST_ONLY", raising=False)
    ns, root = RosClient(namespace="cell1"), None
    try:
        expect = {"/cell1/rcdpr/plan_reconfiguration", "/cell1/rcdpr/get_configuration",
                  "/cell1/rcdpr/pause", "/cell1/rcdpr/compute_feasibility_map/_action/send_goal",
                  "/cell1/rcdpr/execute_plan/_action/send_goal"}
        topics = {"/cell1/rcdpr/compute_feasibility_map/heartbeat", "/cell1/rcdpr/platform_pose",
                  "/cell1/rcdpr/cable_states", "/cell1/rcdpr/exit_point_changes",
                  "/cell1/rcdpr/reconfiguration_done", "/cell1/rcdpr/markers"}
        # the five nodes, and the planner's own map client node (action client + heartbeat)
        five = {"feasibility_node", "planner_node", "planner_node_map_client", "rcdpr_executor",
                "rcdpr_sim_pulley_driver", "rcdpr_sim_winch_driver"}
        g = ns.node
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline:
            services = {n for n, _ in g.get_service_names_and_types()}
            names = {n for n, _ in g.get_topic_names_and_types()}
            nodes = {n for n, s in g.get_node_names_and_namespaces() if s == "/cell1"}
            if expect <= services and topics <= names and five <= nodes:
                break
            time.sleep(0.2)
        assert expect <= services and topics <= names, (sorted(services), sorted(names))
        assert nodes - {"test_client"} == five, nodes                 # (ns is test_client)
        # every name of the five nodes is in the namespace (the graph may still list the nodes
        # of earlier tests in this domain: ask per node)
        nodes = five
        for node in nodes:
            own = [n for f in (g.get_publisher_names_and_types_by_node,
                               g.get_subscriber_names_and_types_by_node,
                               g.get_service_names_and_types_by_node)
                   for n, _ in f(node, "/cell1")]
            own = [n for n in own if n not in ("/rosout", "/parameter_events")]
            assert own and all(n.startswith("/cell1/") for n in own), (node, own)
        root = RosClient(name="root_client")         # (its own clients are at the root)
        assert not root.plan_client.wait_for_service(timeout_sec=1.0)   # nothing at the root
        args = dict(objective="mu4", planner="exact", h1=5, h2=0.05, budget=3)
        resp = ns.plan(problem=case(inner), budget_kind="reconfigurations", timeout=600.0,
                       **args)
        assert resp.error_code == E.NONE, resp.error_msg
        problem = load_problem(inner)
        fmap, core = core_plan(problem, feas_cache, **args, budget_kind="reconfigurations")
        assert_same_plan(resp.plan, core, fmap.key, problem.discretized_path())
        assert resp.plan.budget == 3 and resp.plan.budget_kind == "reconfigurations"
        assert resp.plan.n_reconfigurations == 3 < resp.plan.mu1     # measured: 3 and 20
        # the kind matters: 3 exit-point changes is another (here: the one-step) plan
        changes = ns.plan(problem=case(inner), **args)
        assert changes.error_code == E.NONE and changes.plan.budget_kind == "changes"
        assert changes.plan.mu1 <= 3 < resp.plan.mu1
        _, core_changes = core_plan(problem, feas_cache, **args)
        assert changes.plan.mu1 == core_changes.costs["mu1"]
    finally:
        ns.close()
        if root is not None:
            root.close()
    assert procs.stop("bringup", signal.SIGINT, timeout=30.0) == 0
    log = procs.log("bringup")
    assert all(f"{n} exited with 0" in log for n in ("planner_node", "rcdpr_executor",
                                                      "rcdpr_sim_winch_driver"))


def test_bringup_refuses_bad_parameter_files(tmp_path):
    import subprocess
    bad = tmp_path / "bad.yaml"
    bad.write_text("planner_node: {cache_dir: x}\n")
    for args in (["--params", str(bad)], ["--params", str(tmp_path / "missing.yaml")],
                 ["--nodes", "nope", "--dry-run"]):
        r = subprocess.run([sys.executable, "-m", "rcdpr", "bringup", *args],
                           capture_output=True, text=True, timeout=60)
        assert r.returncode == 2 and "rcdpr bringup: error:" in r.stderr, (args, r.stderr)
    r = subprocess.run([sys.executable, "-m", "rcdpr", "bringup", "--dry-run", "--with-executor"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0
    assert [ln.split(":")[0] for ln in r.stdout.splitlines()] == \
        ["feasibility_node", "planner_node", "rcdpr_executor"]
    assert "--params-file" in r.stdout


def test_conversions_round_trip_plans_configurations_poses(feas_cache):
    """plan_to_msg / plan_from_msg, configuration and pose helpers (no processes).

    On a tubular-inner plan with reconfigurations: on the calibrated case every dominant
    configuration covers P_in alone, so a mu1-first objective gives a single step; the weighted
    mu1 + mu4 objective trades exit-point changes for tension (11 steps, 40 exit-point changes).
    The map is a cache hit when the round-trip tests of this module ran first.
    """
    from rcdpr.mapping.engine import compute_map
    from rcdpr.model import load_problem
    from rcdpr.mapping.store import MapStore
    from rcdpr.planning import plan
    from rcdpr.planning.settings import PlanSettings
    from rcdpr_planner import conversions as conv
    from scipy.spatial.transform import Rotation
    problem = load_problem("tubular-inner")
    fmap = compute_map(problem, store=MapStore(feas_cache))
    core = plan(fmap, problem.configurations(), PlanSettings("weighted:mu1=1,mu4=1", "exact",
                                                             h1=5, h2=0.05))
    assert len(core.steps) > 1
    path = problem.discretized_path()
    rot = Rotation.from_euler("xyz", np.random.default_rng(0).normal(size=(path.n_points, 3)))
    msg = conv.plan_to_msg(core, problem.configurations(), path.positions, rot.as_matrix(),
                           task_id="x", map_id=fmap.key)
    back = conv.plan_from_msg(msg)
    assert back.planner == core.planner and back.objective == core.objective
    np.testing.assert_array_equal(back.assignment, core.assignment)
    for a, b in zip(back.steps, core.steps):
        assert (a.first, a.last, a.config) == (b.first, b.last, b.config)
        assert a.changes == b.changes and a.parameters == b.parameters
        np.testing.assert_array_equal(a.exit_points,
                                      problem.configurations().exit_points([b.config])[0])
    back_costs = conv.plan_from_msg(msg).costs
    for k in ("mu1", "mu2", "mu3", "mu4", "mu5", "mu5_paper"):       # back in SI (mu3 [m])
        assert back_costs[k] == pytest.approx(core.costs[k], rel=1e-15) or np.isnan(core.costs[k])
    np.testing.assert_array_equal(back.meta["positions"], path.positions)
    R = conv.rotations_from_quaternions(back.meta["quaternions"])
    np.testing.assert_allclose(R, rot.as_matrix(), atol=1e-12)
    assert msg.h1 == 5 and msg.h2 == 0.05 and msg.budget == -1 and back.meta["task_id"] == "x"
    # 0-based cables in messages, as in the core and the plan files
    assert [c.cable for c in msg.steps[1].changes] == \
        [c.cable for c in core.steps[1].changes]
    assert sum(len(s.changes) for s in msg.steps) == core.costs["mu1"]
    assert msg.verify_refine == 0 and not msg.steps[1].sequence_wrench    # not checked
    assert {f: getattr(msg, f) for f in conv.SELECTION_FIELDS} == \
        {f: int((core.selection or {}).get(f, 0)) for f in conv.SELECTION_FIELDS}
    paper = plan(fmap, problem.configurations(), PlanSettings("mu4", "paper"))
    pmsg = conv.plan_to_msg(paper, problem.configurations(), path.positions)
    assert {f: getattr(pmsg, f) for f in conv.SELECTION_FIELDS} == \
        {f: paper.selection[f] for f in conv.SELECTION_FIELDS} == conv.plan_from_msg(pmsg).selection
    assert pmsg.n_covers >= pmsg.n_covers_per_class >= 1 and pmsg.n_m >= 1
    # the plan checks: sequences in the steps, the verification in the plan
    from rcdpr.execution.check import check_plan
    check = check_plan(problem, core, path, 4)
    check.annotate(core)
    msg = conv.plan_to_msg(core, problem.configurations(), path.positions)
    assert msg.verify_refine == 4 and msg.violations == [] and check.ok
    assert msg.verify_worst_margin == pytest.approx(check.verification.worst_margin)
    assert msg.verify_worst_interval == check.verification.worst_margin_at.interval
    assert msg.n_supported == check.n_supported
    back = conv.plan_from_msg(msg)
    for k, seq in enumerate(check.sequences, 1):
        s = msg.steps[k]
        assert [c.cable for c in s.changes] == list(seq.order)           # moving order
        assert list(s.sequence_margins) == pytest.approx(list(seq.margins))
        assert s.sequence_wrench == seq.wrench
        assert s.platform_must_be_supported == seq.supported
        assert back.check.sequence_of(k).order == seq.order
    # configuration helpers
    cfg = conv.configuration_to_msg(problem.configurations(), 123)
    idx, params, ep = conv.configuration_from_msg(cfg)
    assert idx == 123 and params == problem.configurations().parameters(123)
    np.testing.assert_array_equal(ep, problem.configurations().exit_points([123])[0])
    assert [e.cable for e in cfg.exit_points] == list(range(8))
    # single pose helper: matrix, quaternion and identity
    p = conv.pose_to_msg([1, 2, 3], rot.as_matrix()[0])
    q = [p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w]
    np.testing.assert_allclose(Rotation.from_quat(q).as_matrix(), rot.as_matrix()[0], atol=1e-12)
    assert conv.pose_to_msg([0, 0, 0]).orientation.w == 1.0


@pytest.mark.parametrize("launch_file, expected", [
    ("rcdpr_planner/launch/rcdpr.launch.py",
     {("rcdpr_feasibility", "feasibility_node", "feasibility_node"),
      ("rcdpr_planner", "planner_node", "planner_node"),
      ("rcdpr_planner", "executor_node", "rcdpr_executor"),
      ("rcdpr_planner", "sim_pulley_driver", "rcdpr_sim_pulley_driver"),
      ("rcdpr_planner", "sim_winch_driver", "rcdpr_sim_winch_driver")}),
    ("rcdpr_feasibility/launch/feasibility.launch.py",
     {("rcdpr_feasibility", "feasibility_node", "feasibility_node")}),
])
@pytest.mark.parametrize("robot", ["", "cell"])
def test_launch_files_start_declared_entry_points_with_the_yaml(launch_file, expected, robot,
                                                                 monkeypatch, tmp_path):
    """launch/launch_ros are not in this venv: run the file against recording stand-ins.

    With ``robot:=CELL.yaml`` every node of rcdpr.launch.py gets, after the parameter file,
    the parameters of ``rcdpr bringup --robot`` (one definition: ``robot_parameters``)."""
    import importlib.util
    import re
    import types

    from rcdpr_planner.bringup import read_params
    root = Path(__file__).resolve().parents[2]
    made = []

    class Rec:
        def __init__(self, *args, **kwargs):
            self.args, self.kwargs = args, kwargs
            made.append(self)

    from cellutil import write_cell12
    from rcdpr_planner.bringup import default_params_file, robot_parameters
    cell = str(write_cell12(tmp_path)) if robot else ""
    values = {"robot": cell, "params": str(default_params_file())}

    class Config(Rec):
        def perform(self, context):
            return values[self.args[0]]

    mods = {"launch": ["LaunchDescription"],
            "launch.actions": ["DeclareLaunchArgument", "OpaqueFunction"],
            "launch.conditions": ["IfCondition"],
            "launch.substitutions": ["LaunchConfiguration", "PathJoinSubstitution",
                                     "PythonExpression"],
            "launch_ros.actions": ["Node"], "launch_ros.substitutions": ["FindPackageShare"]}
    for name, attrs in mods.items():
        mod = types.ModuleType(name)
        for a in attrs:
            setattr(mod, a, type(a, (Config if a == "LaunchConfiguration" else Rec,), {}))
        monkeypatch.setitem(sys.modules, name, mod)
    monkeypatch.setitem(sys.modules, "launch_ros", types.ModuleType("launch_ros"))
    spec = importlib.util.spec_from_file_location("launch_under_test", root / launch_file)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.generate_launch_description()
    for opaque in [r for r in made if type(r).__name__ == "OpaqueFunction"]:
        opaque.kwargs["function"](None)             # the nodes are made at launch time
    nodes = [r for r in made if type(r).__name__ == "Node"]
    assert {(n.kwargs["package"], n.kwargs["executable"], n.kwargs["name"]) for n in nodes} \
        == expected
    over = robot_parameters(cell, read_params(default_params_file())) if cell else {}
    for n in nodes:
        param, *extra = n.kwargs["parameters"]
        assert type(param).__name__ == "LaunchConfiguration" and param.args == ("params",)
        if "rcdpr.launch" in launch_file:
            assert extra == ([over[n.kwargs["name"]]] if cell else [])
        ns = n.kwargs["namespace"]                    # every node in the namespace argument
        assert type(ns).__name__ == "LaunchConfiguration" and ns.args == ("namespace",)
        setup = (root / n.kwargs["package"] / "setup.py").read_text()
        assert re.search(rf"'{n.kwargs['executable']} = ", setup)
    default = [r for r in made if type(r).__name__ == "PathJoinSubstitution"][0].args[0]
    pkg = default[0].args[0]
    sections = read_params(root / pkg / default[1] / default[2])
    assert {n.kwargs["name"] for n in nodes} <= set(sections)


def test_parameter_yaml_matches_the_declared_parameters(tmp_path, monkeypatch):
    """Every key of config/rcdpr.yaml is a declared parameter (rclpy ignores unknown keys)."""
    import rclpy

    from rcdpr_planner.bringup import default_params_file, read_params
    from rcdpr_feasibility.feasibility_node import FeasibilityNode
    from rcdpr_planner.planner_node import PlannerNode
    monkeypatch.setenv("RCDPR_CACHE", str(tmp_path))
    sections = read_params(default_params_file())
    feas_only = read_params(Path(__file__).resolve().parents[2] / "rcdpr_feasibility" /
                            "config" / "feasibility.yaml")
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        shared = sections["/**"]["ros__parameters"]             # robot_file, for every node
        for cls, name in ((FeasibilityNode, "feasibility_node"), (PlannerNode, "planner_node")):
            node = cls(context=ctx)
            declared = set(node._parameters) - {"use_sim_time", "start_type_description_service"}
            merged = {**shared, **sections[name]["ros__parameters"]}
            assert set(merged) == declared, name
            if name in feas_only:
                assert feas_only[name]["ros__parameters"] == merged
            assert str(node.store.root) == str(tmp_path)       # cache_dir "" -> $RCDPR_CACHE
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def test_every_node_parameter_is_described_typed_and_ranged(tmp_path, monkeypatch):
    """Both nodes declare every parameter with a description, its type and, for numbers, a unit
    and a range (rclpy then refuses a value of the wrong type or outside the range)."""
    import rclpy
    from rcl_interfaces.msg import ParameterType as T
    from rclpy.parameter import Parameter

    from rcdpr_feasibility.feasibility_node import FeasibilityNode
    from rcdpr_ros.parameters import descriptor
    from rcdpr_planner.planner_node import PlannerNode
    monkeypatch.setenv("RCDPR_CACHE", str(tmp_path))
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        for cls in (FeasibilityNode, PlannerNode):
            node = cls(context=ctx)
            assert_parameters_described(node, min_count=4)
            node.destroy_node()
        node = PlannerNode(context=ctx)                             # writable: map_timeout
        bad = node.set_parameters([Parameter("map_timeout", value=0.01)])[0]
        assert not bad.successful
        assert node.set_parameters([Parameter("map_timeout", value=30.0)])[0].successful
        assert not node.set_parameters([Parameter("map_timeout", value="soon")])[0].successful
        assert not node.set_parameters([Parameter("cache_dir", value="/x")])[0].successful
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
    d = descriptor(4, "maps kept [-]", range=(1, 10))
    assert (d.type, d.read_only, d.integer_range[0].from_value) == (T.PARAMETER_INTEGER, True, 1)
    assert descriptor([""], "dirs").type == T.PARAMETER_STRING_ARRAY
    with pytest.raises(ValueError, match="range given for a str parameter"):
        descriptor("x", "name", range=(0, 1))
