"""Every long computation has its own deadline and can be cancelled ("stages that
degrade, not die").

For each stage -- the map engine, Step VII, the exact and the paper planner, the verification
between path points, and the planning service that runs the last four -- a tiny deadline stops
it with :class:`rcdpr.errors.DeadlineExceeded` naming the stage (and the parameter that sets
it), and an outer cancel flag stops it with :class:`rcdpr.errors.Cancelled`. The exact planner
polls inside its DP between blocks of path points: polled plans are compared with unpolled
ones (the block split must not change a value), and a flag that turns True after a few polls
stops it part-way.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from rcdpr.deadline import Deadline, poll
from rcdpr.errors import Cancelled, DeadlineExceeded, ProblemError
from rcdpr.planning import exact, plan_exact, plan_paper
from rcdpr.planning.selection import select_configurations
from test_planning import random_case


def expired(stage, knob="some_timeout"):
    d = Deadline(stage, 1e-9, knob)
    time.sleep(0.001)
    return d


class CountingFlag:
    """``should_cancel`` that turns True after ``after`` polls; counts its polls."""

    def __init__(self, after=None):
        self.after, self.calls = after, 0

    def __call__(self):
        self.calls += 1
        return self.after is not None and self.calls > self.after


# ----------------------------------------------------------------------------- Deadline
def test_deadline_names_its_stage_and_knob():
    d = expired("Step VII selection", "selection_timeout")
    with pytest.raises(DeadlineExceeded) as info:
        d()
    text = str(info.value)
    assert "Step VII selection" in text and "selection_timeout" in text and "1e-09 s" in text
    assert isinstance(info.value, Cancelled) and isinstance(info.value, TimeoutError)
    assert Deadline("x", None)() is False and Deadline("x", 0)() is False   # no limit
    assert Deadline("x", 60.0)() is False
    with pytest.raises(Cancelled, match="x: cancelled"):
        Deadline("x", 60.0, should_cancel=lambda: True)()
    for bad in (-1.0, float("nan"), float("inf"), True):
        with pytest.raises(ProblemError, match="knob"):
            Deadline("x", bad, "knob")
    poll(None, "x")
    with pytest.raises(Cancelled, match="stage: cancelled"):
        poll(lambda: True, "stage")


# ----------------------------------------------------------------------------- stages
def test_selection_stops_at_its_deadline_and_on_cancel():
    fm, _ = random_case(3, n_c=6, n_p=30)
    with pytest.raises(DeadlineExceeded, match="Step VII selection"):
        select_configurations(fm, 2, 0.0, should_cancel=expired("Step VII selection"))
    flag = CountingFlag()
    a = select_configurations(fm, 2, 0.0, should_cancel=flag)
    b = select_configurations(fm, 2, 0.0)
    assert flag.calls >= 3 and a.covers == b.covers and a.n_m == b.n_m
    with pytest.raises(Cancelled, match="Step VII selection"):
        select_configurations(fm, 2, 0.0, should_cancel=CountingFlag(after=1))


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("budget", [None, 3])
def test_exact_planner_polled_in_blocks_of_points_gives_the_same_plan(seed, budget,
                                                                      monkeypatch):
    """POLL_WORK = 1: every block is one path point, so the DP is split at every row."""
    fm, cs = random_case(seed + 40, n_c=5, n_p=25)
    free = plan_exact(fm, "mu2", cs, h1=2, h2=0.0, budget=budget)
    monkeypatch.setattr(exact, "POLL_WORK", 1)
    flag = CountingFlag()
    polled = plan_exact(fm, "mu2", cs, h1=2, h2=0.0, budget=budget, should_cancel=flag)
    np.testing.assert_array_equal(polled.assignment, free.assignment)
    assert polled.objective_value == free.objective_value
    assert polled.tradeoff == free.tradeoff
    assert flag.calls >= fm.n_points - 1        # at least one poll per DP row


def test_exact_planner_stops_part_way_and_at_its_deadline(monkeypatch):
    fm, cs = random_case(7, n_c=5, n_p=40)
    monkeypatch.setattr(exact, "POLL_WORK", 1)
    flag = CountingFlag(after=10)                # inside the DP: 10 of ~39 rows
    with pytest.raises(Cancelled, match="exact planner|Step VII"):
        plan_exact(fm, "mu2", cs, h1=2, h2=0.0, should_cancel=flag)
    assert flag.calls == 11
    with pytest.raises(DeadlineExceeded, match="exact planner"):
        plan_exact(fm, "mu2", cs, h1=2, h2=0.0, selection=select_configurations(fm, 2, 0.0),
                   should_cancel=expired("exact planner"))
    with pytest.raises(DeadlineExceeded, match="exact planner"):   # mu5: its own DP passes
        plan_exact(fm, "mu5", cs, h1=2, h2=0.0, selection=select_configurations(fm, 2, 0.0),
                   should_cancel=expired("exact planner"))


def test_paper_planner_stops_at_its_deadline():
    fm, cs = random_case(8, n_c=5, n_p=30)
    sel = select_configurations(fm, 2, 0.0)
    with pytest.raises(DeadlineExceeded, match="paper planner"):
        plan_paper(fm, "mu1", cs, selection=sel, should_cancel=expired("paper planner"))
    flag = CountingFlag()
    a = plan_paper(fm, "mu1", cs, selection=sel, budget=80, should_cancel=flag)
    b = plan_paper(fm, "mu1", cs, selection=sel, budget=80)
    np.testing.assert_array_equal(a.assignment, b.assignment)
    assert flag.calls >= 3                       # graph, clamp pass, search


# ----------------------------------------------------------------------------- with a problem
@pytest.fixture(scope="module")
def outer():
    from test_planning_service_checks import known_of
    from rcdpr.mapping.engine import compute_map
    k = known_of()
    return k, compute_map(k.problem)


def test_map_computation_stops_at_its_deadline(outer):
    from rcdpr.mapping.engine import compute_map
    known, _ = outer
    with pytest.raises(DeadlineExceeded, match="feasibility map computation"):
        compute_map(known.problem, chunk_size=1, workers=1,
                    should_cancel=expired("feasibility map computation", "compute_timeout"))


def test_verification_stops_at_its_deadline(outer):
    from rcdpr.execution.check import check_plan
    from rcdpr.planning import plan
    from test_planning_service_checks import SETTINGS
    known, fmap = outer
    p = plan(fmap, known.problem.configurations(), SETTINGS)
    with pytest.raises(DeadlineExceeded, match="verification"):
        check_plan(known.problem, p, known.path,
                   should_cancel=expired("verification between path points"))
    flag = CountingFlag()
    assert check_plan(known.problem, p, known.path, should_cancel=flag).ok
    assert flag.calls >= 2


@pytest.mark.parametrize("knob, stage", [("selection_timeout", "Step VII selection"),
                                         ("planner_timeout", "exact planner"),
                                         ("verify_timeout", "verification")])
def test_service_stages_have_their_own_deadlines(outer, knob, stage, monkeypatch):
    """A deadline of 1 ns on one stage: that stage fails naming itself and its parameter; the
    failure is not remembered (the next request computes again), the other stages are free."""
    from test_planning_service_checks import SETTINGS, serve
    from rcdpr.app.planning import PlanningService
    known, fmap = outer
    service = PlanningService(lambda *a: fmap, verify_refine=10, **{knob: 1e-9})
    for _ in range(2):
        with pytest.raises(DeadlineExceeded) as info:
            serve(service, known, fmap)
        assert stage in str(info.value) and knob in str(info.value)
    ok = PlanningService(lambda *a: fmap, verify_refine=10, **{knob: 600.0})
    assert serve(ok, known, fmap).check.ok
    assert SETTINGS.planner == "exact"
    with pytest.raises(ProblemError, match=knob):
        PlanningService(lambda *a: fmap, **{knob: -1.0})


def test_service_close_cancels_a_running_stage(outer):
    from test_planning_service_checks import serve
    from rcdpr.app.planning import PlanningService
    known, fmap = outer
    service = PlanningService(lambda *a: fmap)
    service.close()
    with pytest.raises(Cancelled, match="cancelled"):
        serve(service, known, fmap)
