"""PlanningService and a map source that dies, without ROS.

The fake source is a flag (``alive``) and a fetch that blocks until it is aborted or released,
as the planner node's fetch blocks on a goal whose server was SIGKILLed. Every wait in these
tests has a bound; the times asserted are upper bounds with a wide margin over the liveness
poll period (0.05 s here).
"""

import math
import threading
import time

import pytest

from rcdpr.app.planning import (check_timeout, Known, MapTimeout, MapUnavailable,
                                    PlanningService)
from rcdpr.planning.settings import PlanSettings, SettingsError
from test_planning import random_case
from test_planning_service import Problem, run_threads, wait_for_waiters


class DyingSource:
    """A map source whose fetch blocks until released or aborted; ``alive`` is a flag."""

    def __init__(self, fmap):
        self.fmap = fmap
        self.up = True
        self.calls = 0
        self.aborted = 0
        self.entered = threading.Event()
        self.release = threading.Event()

    def alive(self):
        return self.up

    def __call__(self, source, key, timeout, abort=None):
        self.calls += 1
        self.entered.set()
        while not self.release.wait(0.01):
            if abort is not None and abort.is_set():
                self.aborted += 1
                raise RuntimeError("aborted")     # whatever the fetch raises is not seen
        return self.fmap


@pytest.fixture
def case():
    fm, cs = random_case(3, n_c=4, n_p=30)
    return fm, Known(Problem(cs), None, "b" * 64)


@pytest.mark.parametrize("bad", [0, 0.0, -1.0, -1e-9, math.nan, math.inf, -math.inf, True])
def test_a_timeout_not_finite_and_positive_is_invalid_and_nothing_is_fetched(case, bad):
    fm, known = case
    src = DyingSource(fm)
    service = PlanningService(src, alive=src.alive)
    with pytest.raises(SettingsError, match="timeout") as err:
        service.serve(PlanSettings(), build=lambda: known.problem, source="msg", timeout=bad)
    assert err.value.field == "timeout"
    with pytest.raises(SettingsError, match="finite time > 0"):
        service.fmap(known.key, "msg", timeout=bad)
    assert src.calls == 0 and service.n_fetches == 0           # no goal was sent


def test_check_timeout_accepts_positive_times():
    assert check_timeout(1e-3) == 1e-3 and check_timeout(600) == 600.0
    with pytest.raises(SettingsError, match="seconds"):
        check_timeout("soon")


def test_every_waiting_request_fails_promptly_when_the_source_dies_then_recovers(case):
    fm, known = case
    src = DyingSource(fm)
    service = PlanningService(src, alive=src.alive, liveness_poll=0.05)
    threads, out = run_threads(lambda: service.fmap(known.key, "msg", timeout=600.0), n=5)
    assert src.entered.wait(10.0)
    wait_for_waiters(service, known.key, 4)                    # 5 requests wait for one fetch
    t0 = time.monotonic()
    src.up = False                                             # the node is SIGKILLed
    for t in threads:
        t.join(10.0)
    took = time.monotonic() - t0
    assert took < 2.0, took                                    # not the 600 s timeout
    assert all(v is None and isinstance(e, MapUnavailable) for v, e in out), out
    assert all("stopped showing signs of life" in str(e) for _, e in out)
    assert src.aborted == 1                                    # the fetch was told to stop
    # the source comes back: the next requests fetch again and get the map
    src.up, src.entered = True, threading.Event()
    src.release.set()
    threads, out = run_threads(lambda: service.fmap(known.key, "msg", timeout=600.0), n=5)
    for t in threads:
        t.join(10.0)
    assert all(e is None and v[0] is fm for v, e in out), out
    assert src.calls == 2


def test_a_source_that_is_not_alive_is_waited_for_up_to_source_timeout(case):
    fm, known = case
    src = DyingSource(fm)
    src.up = False
    src.release.set()
    service = PlanningService(src, alive=src.alive, source_timeout=0.3, liveness_poll=0.05)
    t0 = time.monotonic()
    with pytest.raises(MapUnavailable, match="not alive"):
        service.fmap(known.key, "msg", timeout=600.0)
    assert 0.25 < time.monotonic() - t0 < 3.0 and src.calls == 0
    # it comes up while a request waits for it: the request is served
    service = PlanningService(src, alive=src.alive, source_timeout=30.0, liveness_poll=0.05)
    threading.Timer(0.2, lambda: setattr(src, "up", True)).start()
    assert service.fmap(known.key, "msg", timeout=600.0) == (fm, False)


def test_the_request_timeout_still_ends_a_live_but_slow_fetch(case):
    fm, known = case
    src = DyingSource(fm)
    service = PlanningService(src, alive=src.alive, liveness_poll=0.05)
    t0 = time.monotonic()
    with pytest.raises(MapTimeout):
        service.fmap(known.key, "msg", timeout=0.3)
    assert time.monotonic() - t0 < 3.0 and src.aborted == 1


def test_close_ends_every_wait_at_once(case):
    fm, known = case
    src = DyingSource(fm)
    service = PlanningService(src, alive=src.alive, liveness_poll=0.05)
    threads, out = run_threads(lambda: service.fmap(known.key, "msg", timeout=600.0), n=3)
    assert src.entered.wait(10.0)
    other = DyingSource(fm)
    other.up = False                                           # waits for a source to appear
    waiting = PlanningService(other, alive=other.alive, source_timeout=600.0, liveness_poll=0.05)
    t2, out2 = run_threads(lambda: waiting.fmap(known.key, "msg", timeout=600.0), n=1)
    t0 = time.monotonic()
    service.close()
    waiting.close()
    for t in threads + t2:
        t.join(10.0)
    assert time.monotonic() - t0 < 2.0
    assert all(isinstance(e, MapUnavailable) and "shutting down" in str(e)
               for _, e in out + out2), out + out2
