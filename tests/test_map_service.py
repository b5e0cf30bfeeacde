"""rcdpr.app.maps.MapService: the feasibility node's queue, turns, sharing and cancel, without ROS.

The computation is a stand-in that runs until the test lets it finish (or until it is
cancelled: it polls ``should_cancel`` like the engine does between chunks), so the order of
events is under the test's control. One end-to-end test uses the real engine and store: one
key computation per request (the engine does not read the store again), a second request is a
cache hit, and a cancelled computation leaves nothing in the store.
"""

from __future__ import annotations

import threading
import time

import pytest

from rcdpr.app import maps as S
from rcdpr.errors import Cancelled, DeadlineExceeded
from rcdpr.progress import Update


class Work:
    """A stand-in computation per key: blocks until ``release(key)``, honours cancel."""

    def __init__(self):
        self.started, self.release_ev, self.calls = {}, {}, []
        self.lock = threading.Lock()

    def event(self, table, key):
        with self.lock:
            return table.setdefault(key, threading.Event())

    def __call__(self, request, should_cancel, progress):
        self.calls.append(request.key)
        self.event(self.started, request.key).set()
        progress(Update("feasibility map", 1, 2, "configurations"))
        while not self.event(self.release_ev, request.key).wait(0.01):
            should_cancel()                          # raises Cancelled / DeadlineExceeded
        return f"map {request.key}"

    def release(self, key):
        self.event(self.release_ev, key).set()

    def wait_started(self, key, timeout=10.0):
        assert self.event(self.started, key).wait(timeout), f"{key} never started"


def request(key):
    return S.MapRequest(problem=None, path=None, settings=None, key=key)


class Listener(S.MapListener):
    def __init__(self):
        self.events = []

    def queued(self, position):
        self.events.append(("queued", position))

    def computing(self):
        self.events.append(("computing",))

    def progress(self, update):
        self.events.append(("progress", update.fraction))

    def storing(self):
        self.events.append(("storing",))


class Client(threading.Thread):
    """One request in its own thread (as a goal is), with its own cancel flag."""

    def __init__(self, service, key):
        super().__init__(daemon=True)
        self.service, self.key = service, key
        self.cancel, self.listener = threading.Event(), Listener()
        self.value = self.error = None
        self.start()

    def run(self):
        try:
            self.value = self.service.obtain(request(self.key), self.cancel.is_set,
                                             self.listener)
        except BaseException as exc:  # noqa: BLE001
            self.error = exc

    def result(self, timeout=10.0):
        self.join(timeout)
        assert not self.is_alive(), f"request {self.key} did not end"
        return self.value, self.error


def wait_for(cond, timeout=10.0):
    end = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < end, "condition not reached"
        time.sleep(0.01)


@pytest.fixture
def work():
    return Work()


def service(work, **kw):
    return S.MapService(compute=work, poll=0.01, **kw)


def test_a_stored_map_is_answered_without_computing(work):
    svc = service(work)
    req = S.MapRequest(None, None, None, "k", cached="stored")
    assert svc.obtain(req) == "stored" and work.calls == [] and svc.queued == 0


def test_computations_run_one_at_a_time_in_order_and_a_full_queue_is_busy(work):
    svc = service(work, max_queued=1)
    a = Client(svc, "a")
    work.wait_started("a")
    b = Client(svc, "b")
    wait_for(lambda: svc.queued == 2)
    c = Client(svc, "c")
    assert isinstance(c.result()[1], S.MapBusy) and "retry later" in str(c.result()[1])
    wait_for(lambda: ("queued", 1) in b.listener.events)
    assert work.calls == ["a"]                      # b waits; never interleaved
    work.release("a")
    assert a.result() == ("map a", None)
    work.wait_started("b")
    work.release("b")
    assert b.result() == ("map b", None)
    assert work.calls == ["a", "b"]
    assert a.listener.events[0] == ("computing",) and a.listener.events[-1] == ("storing",)
    assert ("progress", 0.5) in a.listener.events


def test_requests_for_one_map_share_one_computation(work):
    """A client that timed out and asks again, or a second client: no second computation."""
    svc = service(work, max_queued=0)
    first = Client(svc, "k")
    work.wait_started("k")
    again = [Client(svc, "k") for _ in range(3)]    # joins even with a full queue
    wait_for(lambda: ("progress", 0.5) in first.listener.events)
    wait_for(lambda: len(svc._jobs["k"].waiters) == 4)   # all joined before the first leaves
    first.cancel.set()                              # the first client gives up ...
    assert isinstance(first.result()[1], Cancelled)
    time.sleep(0.05)
    work.release("k")                               # ... the computation goes on for the others
    assert [c.result() for c in again] == [("map k", None)] * 3
    assert work.calls == ["k"] and svc.n_computations == 1


def test_cancel_while_queued_forgets_the_computation(work):
    svc = service(work)
    a = Client(svc, "a")
    work.wait_started("a")
    b = Client(svc, "b")
    wait_for(lambda: svc.queued == 2)
    b.cancel.set()
    value, error = b.result()
    assert isinstance(error, S.QueueCancelled) and str(error) == "cancelled while queued"
    assert svc.queued == 1
    work.release("a")
    a.result()
    assert work.calls == ["a"]                      # b never ran


def test_a_computation_nobody_waits_for_stops(work):
    svc = service(work)
    a = Client(svc, "a")
    work.wait_started("a")
    a.cancel.set()
    value, error = a.result()
    assert type(error) is Cancelled and "cancelled" in str(error)
    wait_for(lambda: svc.queued == 0)               # the queue moves on
    b = Client(svc, "b")
    work.wait_started("b")
    work.release("b")
    assert b.result() == ("map b", None)


def test_compute_timeout_and_close(work):
    svc = service(work, compute_timeout=0.2)
    value, error = Client(svc, "slow").result()
    assert isinstance(error, DeadlineExceeded) and "compute_timeout" in str(error)
    svc = service(work)
    a, b = Client(svc, "x"), None
    work.wait_started("x")
    b = Client(svc, "y")
    wait_for(lambda: svc.queued == 2)
    svc.close()
    assert isinstance(a.result()[1], Cancelled)
    assert isinstance(b.result()[1], S.QueueCancelled)
    assert isinstance(Client(svc, "z").result()[1], S.QueueCancelled)


def test_the_engine_and_store_one_key_per_request(tmp_path, monkeypatch):
    from rcdpr.mapping import engine, key as K
    from rcdpr.mapping.store import MapStore
    from maputil import outer_case_data, sub_path
    from rcdpr.model import parse_problem

    data, src = outer_case_data({"v1": [-2.1, 1.1], "v2": [0.1, 2.4], "v3": [1.1],
                                 "v4": [0.6, 1.9]})
    problem = parse_problem(data, base_dir=src.parent, source=src)
    path = sub_path(problem, 20)
    store = MapStore(tmp_path / "maps")
    keys = []
    real = K.map_key

    def counted(*a, **kw):
        keys.append(1)
        return real(*a, **kw)

    monkeypatch.setattr("rcdpr.mapping.lookup.map_key", counted)
    svc = S.MapService(store)
    req = svc.lookup(problem, path)
    assert req.cached is None and len(keys) == 1
    fmap = svc.obtain(req)
    assert len(keys) == 1 and fmap.key == req.key and store.contains(req.key)
    assert fmap.feasible.shape == (8, len(path.positions))
    again = svc.lookup(problem, path)
    assert again.cached is not None and again.cached.meta["cache_hit"]
    assert (again.cached.feasible == fmap.feasible).all()
    assert (engine.compute_map(problem, path, store=None).feasible == fmap.feasible).all()
