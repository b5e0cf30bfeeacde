"""PlanningService without ROS: concurrent requests, one fetch per map, failures, retries, caches.

The map source is a fake ``fetch`` that counts its calls and blocks until the test releases it,
so "N requests arrived while the map was being fetched" is a fact the test waits for (the
single-flight's waiter count), not a sleep. Plans are checked against ``planning.plan`` called
directly on the same map.
"""

import copy
import threading
import types

import numpy as np
import pytest

from rcdpr.errors import PlanningError, ProblemError
from rcdpr.mapping.fmap import FeasibilityMap
from rcdpr.mapping.store import MapStore
from rcdpr.planning import planner as planner_module
from rcdpr.planning import selection as selection_module
from rcdpr.planning.planner import plan
from rcdpr.app.planning import (FetchRetry, Known, MapFetchError, MapTimeout,
                                    MapUnavailable, PlanningService, SingleFlight,
                                    UnknownMapError)
from rcdpr.planning.settings import PlanSettings, SettingsError
from test_planning import random_case

N_THREADS = 12


class Problem:
    """Stand-in for a resolved Problem: its configuration set, and no source file or objects
    for the no-plan diagnosis to name."""

    source = None
    environment = types.SimpleNamespace(objects=())

    def __init__(self, configurations):
        self._cs = configurations

    def configurations(self):
        return self._cs


class Fetch:
    """Fake map source: counts calls, blocks until released, then returns or raises."""

    def __init__(self, fmap=None, error=None, copies=False):
        self.fmap, self.error, self.copies = fmap, error, copies
        self.calls = 0
        self.entered = threading.Event()
        self.release = threading.Event()

    def __call__(self, source, key, timeout):
        self.calls += 1
        self.entered.set()
        assert self.release.wait(10.0), "test never released the fetch"
        if self.error is not None:
            raise self.error
        return copy.copy(self.fmap) if self.copies else self.fmap


def run_threads(fn, n=N_THREADS):
    """Run ``fn()`` in ``n`` threads; list of (value, exception) per thread."""
    out = [None] * n

    def work(i):
        try:
            out[i] = (fn(), None)
        except Exception as exc:  # noqa: BLE001 - recorded for the test
            out[i] = (None, exc)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(n)]
    for t in threads:
        t.start()
    return threads, out


def wait_for_waiters(service, key, n):
    for _ in range(1000):
        if service._map_flights.waiters(key) == n:
            return
        threading.Event().wait(0.01)
    raise AssertionError(f"{service._map_flights.waiters(key)} waiters, expected {n}")


@pytest.fixture
def case():
    fm, cs = random_case(3, n_c=4, n_p=30)
    return fm, Known(Problem(cs), None, "a" * 64)


def test_concurrent_requests_for_one_map_share_one_fetch(case):
    fm, known = case
    fetch = Fetch(fm)
    service = PlanningService(fetch)
    threads, out = run_threads(lambda: service.fmap(known.key, "source", timeout=10.0))
    assert fetch.entered.wait(10.0)
    wait_for_waiters(service, known.key, N_THREADS - 1)      # all others wait for that fetch
    fetch.release.set()
    for t in threads:
        t.join(10.0)
    assert fetch.calls == 1
    assert all(e is None for _, e in out), out
    assert all(v[0] is fm and v[1] is False for v, _ in out)  # not held before the request
    assert service.fmap(known.key, "source") == (fm, True)   # now a cache hit, no fetch
    assert fetch.calls == 1


def test_failing_fetch_reaches_every_waiter_and_the_next_request_fetches_again(case):
    fm, known = case
    boom = MapFetchError("feasibility node error 104: compute failed")
    fetch = Fetch(error=boom)
    service = PlanningService(fetch)
    threads, out = run_threads(lambda: service.fmap(known.key, "source", timeout=10.0))
    assert fetch.entered.wait(10.0)
    wait_for_waiters(service, known.key, N_THREADS - 1)
    fetch.release.set()
    for t in threads:
        t.join(10.0)
    assert fetch.calls == 1
    assert all(v is None and e is boom for v, e in out), out  # the same error for all
    fetch.error, fetch.fmap = None, fm                        # the failure is not remembered
    assert service.fmap(known.key, "source") == (fm, False)
    assert fetch.calls == 2


def test_waiter_times_out_on_its_own_timeout_while_the_fetch_goes_on(case):
    fm, known = case
    fetch = Fetch(fm)
    service = PlanningService(fetch)
    threads, out = run_threads(lambda: service.fmap(known.key, "source", timeout=10.0), n=1)
    assert fetch.entered.wait(10.0)
    with pytest.raises(MapTimeout, match="not ready within 0.05 s"):
        service.fmap(known.key, "source", timeout=0.05)
    fetch.release.set()
    threads[0].join(10.0)
    assert out[0] == ((fm, False), None) and fetch.calls == 1


def test_fetch_retries_are_bounded(case):
    fm, known = case
    calls = []

    def flaky(source, key, timeout):
        calls.append(timeout)
        if len(calls) < 3:
            raise FetchRetry("the map source did not answer")
        return fm

    service = PlanningService(flaky, fetch_attempts=3)
    assert service.fmap(known.key, "s", timeout=60.0) == (fm, False)
    assert len(calls) == 3 and calls == sorted(calls, reverse=True)   # time left shrinks
    calls.clear()
    service = PlanningService(flaky, fetch_attempts=2)
    with pytest.raises(MapUnavailable, match=r"did not answer \(2 attempts\)"):
        service.fmap(known.key, "s")
    assert len(calls) == 2
    with pytest.raises(ProblemError, match="fetch_attempts"):
        PlanningService(flaky, fetch_attempts=0)


def test_a_stored_map_of_another_shape_is_fetched_again(case, tmp_path):
    """A map in the store whose shape is not the problem's (``shape``) is not served: it is
    deleted and fetched again, as ``rcdpr map`` / ``rcdpr plan`` treat it."""
    fm, known = case
    store = MapStore(tmp_path)
    fetch = Fetch(fm, copies=True)
    fetch.release.set()
    PlanningService(fetch, store=store).fmap(known.key, "s")
    assert fetch.calls == 1 and store.contains(known.key)
    shape = tuple(fm.feasible.shape)
    got, from_cache = PlanningService(fetch, store=store).fmap(known.key, "s", shape=shape)
    assert from_cache and fetch.calls == 1                      # the right shape: served
    wrong = (shape[0] + 1, shape[1])
    got, from_cache = PlanningService(fetch, store=store).fmap(known.key, "s", shape=wrong)
    assert not from_cache and fetch.calls == 2


def test_a_map_with_another_key_is_refused(case):
    fm, known = case
    fm.key = "d" * 64
    service = PlanningService(lambda s, k, t: fm)
    with pytest.raises(MapFetchError, match="expected aaaa"):
        service.fmap(known.key, "s")
    with pytest.raises(MapFetchError, match="no map"):
        PlanningService(lambda s, k, t: None).fmap(known.key, "s")


def test_maps_from_memory_store_and_lru(case, tmp_path):
    fm, known = case
    store = MapStore(tmp_path)
    fetch = Fetch(fm, copies=True)                            # a new map object per fetch
    fetch.release.set()
    service = PlanningService(fetch, store=store, max_maps=1)
    assert service.fmap(known.key, "s")[1] is False
    assert store.contains(known.key)                          # fetched maps are stored
    # a new service (a restarted node) finds it in the store without fetching
    fresh = PlanningService(fetch, store=store)
    got, from_cache = fresh.fmap(known.key)                   # no source needed when held
    assert from_cache and fetch.calls == 1
    np.testing.assert_array_equal(got.feasible, fm.feasible)
    # LRU of one map: a second key evicts the first from memory (the store still has it)
    other = Known(known.problem, None, "b" * 64)
    service.fmap(other.key, "s")
    assert fetch.calls == 2
    assert service.fmap(known.key, "s")[1] is True and fetch.calls == 2   # from the store
    nostore = PlanningService(fetch, max_maps=1)
    nostore.fmap(known.key, "s")
    nostore.fmap(other.key, "s")
    nostore.fmap(known.key, "s")
    assert fetch.calls == 5                                   # evicted and not stored


def test_unknown_maps(case):
    fm, known = case
    service = PlanningService(Fetch(fm))
    with pytest.raises(UnknownMapError, match="send the problem once"):
        service.known(known.key)
    with pytest.raises(UnknownMapError, match="no longer cached"):
        service.fmap(known.key, source=None)


def test_plans_are_memoized_and_planned_once_for_concurrent_requests(case, monkeypatch):
    fm, known = case
    calls = []
    gate = threading.Event()

    def counting_plan(*args, **kwargs):
        calls.append(args[2])
        assert gate.wait(10.0)
        return plan(*args, **kwargs)

    monkeypatch.setattr(planner_module, "plan", counting_plan)
    service = PlanningService(Fetch(fm))
    s = PlanSettings(objective="mu2", planner="exact", h1=2, h2=0.0)
    threads, out = run_threads(lambda: service.plan(known, fm, s))
    while not calls:
        threading.Event().wait(0.01)
    for _ in range(1000):
        if service._plan_flights.waiters((known.key, s)) == N_THREADS - 1:
            break
        threading.Event().wait(0.01)
    gate.set()
    for t in threads:
        t.join(10.0)
    assert calls == [s]
    first = out[0][0]
    assert all(v is first for v, _ in out)
    expected = plan(fm, known.problem.configurations(), s)
    np.testing.assert_array_equal(first.assignment, expected.assignment)
    assert first.costs == expected.costs and first.settings == s
    # equal settings built anew hit the memo; other settings plan again
    assert service.plan(known, fm, PlanSettings(objective="mu2", planner="exact", h1=2,
                                                h2=0.0)) is first
    service.plan(known, fm, s.replace(objective="mu1"))
    assert len(calls) == 2


def test_step_vii_is_selected_once_per_map_and_thresholds(case, monkeypatch):
    fm, known = case
    calls = []
    real = selection_module.select_configurations

    def counting(fmap, h1, h2, **kw):
        calls.append((h1, h2))
        return real(fmap, h1, h2, **kw)

    monkeypatch.setattr(selection_module, "select_configurations", counting)
    service = PlanningService(Fetch(fm))
    s = PlanSettings(objective="mu2", planner="exact", h1=2, h2=0.0)
    for objective, planner in (("mu2", "exact"), ("mu4", "exact"), ("lex:mu1,mu3", "paper")):
        got = service.plan(known, fm, s.replace(objective=objective, planner=planner))
        want = plan(fm, known.problem.configurations(), got.settings)    # selects by itself
        np.testing.assert_array_equal(got.assignment, want.assignment)
        assert got.costs == want.costs
    assert calls.count((2, 0.0)) == 1                         # the service selected once
    service.plan(known, fm, s.replace(h2=0.1))
    assert calls.count((2, 0.1)) == 1


def test_concurrent_requests_for_one_problem_build_it_once():
    from rcdpr.model import load_problem
    problem = load_problem("tubular-inner")
    builds = []
    gate = threading.Event()

    def build():
        builds.append(1)
        assert gate.wait(10.0)
        return problem

    service = PlanningService(Fetch())
    threads, out = run_threads(lambda: service.problem(build, digest="case:tubular-inner"))
    while not builds:
        threading.Event().wait(0.01)
    for _ in range(1000):
        if service._problem_flights.waiters("case:tubular-inner") == N_THREADS - 1:
            break
        threading.Event().wait(0.01)
    gate.set()
    for t in threads:
        t.join(10.0)
    assert len(builds) == 1
    assert all(v is out[0][0] for v, _ in out) and out[0][1] is None
    assert service.known(out[0][0].key) is out[0][0]
    service.problem(build)                                    # no digest: built every time
    assert len(builds) == 2


def test_planner_errors_keep_their_type_or_become_settings_errors(case):
    fm, known = case
    service = PlanningService(Fetch(fm))
    with pytest.raises(SettingsError) as e:                  # exact planner: mu5 only alone
        service.plan(known, fm, PlanSettings(objective="weighted:mu5=1,mu1=1",
                                             planner="exact", h1=2, h2=0.0))
    assert e.value.field == "cost"
    f = np.zeros((2, 10), bool)
    f[0, :4] = True
    f[1, 6:] = True
    gap = Known(known.problem, None, "c" * 64)
    with pytest.raises(PlanningError, match=r"path points \(0-based\) 4-5:"):
        service.plan(gap, FeasibilityMap.from_feasible(f), PlanSettings(objective="mu2",
                                                                        h1=2, h2=0.0))


def test_serve_builds_a_problem_once_per_digest_and_answers_by_map_id():
    from rcdpr.model import load_problem
    problem = load_problem("tubular-inner")
    path = problem.discretized_path()
    n_c = problem.configurations().n_configs
    f = np.zeros((n_c, path.n_points), bool)
    f[5] = True                                               # one configuration covers all
    fm = FeasibilityMap.from_feasible(f)
    fetch = Fetch(fm)
    fetch.release.set()
    builds = []

    def build():
        builds.append(1)
        return problem

    service = PlanningService(fetch)
    s = PlanSettings(objective="mu1", planner="exact")
    a = service.serve(s, build=build, digest="case:tubular-inner", source="msg")
    b = service.serve(s, build=build, digest="case:tubular-inner", source="msg")
    assert len(builds) == 1 and fetch.calls == 1
    assert not a.map_from_cache and b.map_from_cache and a.plan is b.plan
    assert a.known.path.n_points == path.n_points
    assert [st.config for st in a.plan.steps] == [5]
    c = service.serve(s, map_id=a.known.key)
    assert c.plan is a.plan and c.known is a.known


def test_single_flight_runs_again_after_completion():
    sf = SingleFlight()
    assert sf.run("k", lambda: 1) == 1 and sf.run("k", lambda: 2) == 2
    assert sf.waiters("k") == 0
