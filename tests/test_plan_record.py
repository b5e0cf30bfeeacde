"""Typed plans: ``Plan`` -> dict -> JSON -> ``Plan`` is the same plan, and the dictionary is the
plan-file format (steps ``{first, last, config, parameters, changes: [{cable, from, to}],
sequence}``, ``meta.verification``) built here independently from the assignment, the
configurations and the check."""

import json

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from maputil import outer_case_data, PLAN_VALUES

from rcdpr.app.planning import check_and_annotate
from rcdpr.errors import ProblemError
from rcdpr.io.plan_io import load_plan, plan_dict, write_plan
from rcdpr.mapping.engine import compute_map
from rcdpr.model import parse_problem
from rcdpr.planning import Plan, costs as C, plan as make_plan
from rcdpr.planning.plan_check import PlanCheck, ReconfigurationSequence
from rcdpr.planning.settings import PlanSettings
from rcdpr.planning.steps import ExitPointChange, PlanStep


@pytest.fixture(scope="module")
def checked():
    data, src = outer_case_data(PLAN_VALUES)
    problem = parse_problem(data, base_dir=src.parent, source=src)
    fmap = compute_map(problem)
    plan = make_plan(fmap, problem.configurations(), PlanSettings(planner="exact", h1=10, h2=0.05))
    assert len(plan.steps) > 2
    check = check_and_annotate(problem, plan, refine=2)
    return problem, plan, check


def file_format(plan, configurations, check) -> dict:
    """The plan file's steps and meta, written out from the assignment, as plan files have them."""
    steps = []
    segs = C.segments(plan.assignment)
    for n, (c, first, last) in enumerate(segs):
        ep = configurations.exit_points(np.array([c]))[0]
        step = {"first": first, "last": last, "config": c,
                "parameters": dict(configurations.parameters(c)), "changes": []}
        if n:
            old = configurations.exit_points(np.array([segs[n - 1][0]]))[0]
            seq = check.sequences[n - 1]
            moved = np.flatnonzero(C.moved_cables(old, ep))
            assert sorted(seq.order) == moved.tolist()
            step["changes"] = [{"cable": int(i), "from": old[i].tolist(), "to": ep[i].tolist()}
                               for i in seq.order]              # in the sequence's order
            step["sequence"] = seq.to_dict()
        steps.append(step)
    meta = {k: v for k, v in plan.meta.items()}
    meta["verification"] = check.verification.to_dict()
    meta["n_supported_reconfigurations"] = sum(bool(s.supported) for s in check.sequences)
    return {"steps": steps, "meta": meta}


def test_a_checked_plan_round_trips_through_json_in_the_file_format(checked, tmp_path):
    problem, plan, check = checked
    d = plan_dict(plan)
    want = json.loads(json.dumps(file_format(plan, problem.configurations(), check)))
    assert d["steps"] == want["steps"] and d["meta"] == want["meta"]
    assert list(d) == ["planner", "objective", "budget", "budget_kind", "objective_value",
                       "costs", "n_points", "steps", "assignment", "tradeoff", "selection",
                       "graph", "meta"]
    text = json.dumps(d, indent=1)
    back = Plan.from_dict(json.loads(text))
    assert back.steps == plan.steps and back.check.verification == check.verification
    assert [s.to_dict() for s in back.check.sequences] == [s.to_dict() for s in check.sequences]
    assert back.check.handover_points == check.handover_points
    np.testing.assert_array_equal(back.assignment, plan.assignment)
    assert back.costs == pytest.approx(plan.costs, rel=1e-15)   # mu3 via millimetres
    assert json.dumps(plan_dict(back), indent=1) == text
    write_plan(plan, tmp_path)
    assert plan_dict(load_plan(tmp_path / "plan.json")) == d == plan_dict(
        load_plan(tmp_path / "plan.yaml"))


def test_an_older_plan_file_loads():
    """No assignment, steps without parameters / changes, ``mu3`` in metres, no check."""
    old = {"planner": "paper", "objective": "mu1", "objective_value": 0.5,
           "costs": {"mu1": 3, "mu3": 0.002},
           "steps": [{"first": 0, "last": 4, "config": 7}, {"first": 5, "last": 9, "config": 2}]}
    p = Plan.from_dict(old)
    assert p.steps == (PlanStep(0, 4, 7), PlanStep(5, 9, 2)) and p.check is None
    assert p.assignment.tolist() == [7] * 5 + [2] * 5 and p.costs == {"mu1": 3, "mu3": 0.002}
    with pytest.raises(ProblemError) as e:
        Plan.from_dict({"steps": [{"first": 0, "last": 4, "config": 7,
                                   "changes": [{"cable": 1, "from": [0, 0]}]}]})
    assert e.value.field == "plan.steps[0].changes[0]"


finite = st.floats(-1e3, 1e3, allow_nan=False)
xyz = st.tuples(finite, finite, finite)
margin = st.one_of(finite, st.just(float("inf")))


@st.composite
def plans(draw):
    lengths = draw(st.lists(st.integers(1, 5), min_size=1, max_size=5))
    m = draw(st.integers(1, 4))
    steps, first = [], 0
    for k, n in enumerate(lengths):
        changes = () if k == 0 else tuple(
            ExitPointChange(c, draw(xyz), draw(xyz))
            for c in draw(st.lists(st.integers(0, m - 1), unique=True, max_size=m)))
        steps.append(PlanStep(first, first + n - 1, draw(st.integers(0, 99)),
                              draw(st.dictionaries(st.sampled_from("uvw"), finite)), changes))
        first += n
    seqs = tuple(ReconfigurationSequence(
        order=tuple(ch.cable for ch in s.changes),
        margins=tuple(draw(finite) for _ in s.changes), min_margin=draw(margin),
        wrench=draw(st.sampled_from(("task", "weight", "none"))), supported=draw(st.booleans()),
        lengths_old=np.array([draw(finite) for _ in range(m)]),
        lengths_new=np.array([draw(finite) for _ in range(m)]),
        task_min_margin=draw(margin), search=draw(st.sampled_from(("exact", "beam:110"))))
        for s in steps[1:])
    assignment = np.repeat([s.config for s in steps], lengths)
    plan = Plan("exact", "mu1", assignment, tuple(steps), {"mu1": sum(map(len, (
        s.changes for s in steps)))}, draw(finite), meta={"time_search_s": draw(finite)})
    if draw(st.booleans()):
        plan.check = PlanCheck(None, seqs, tuple(s.first for s in steps[1:]))
    return plan


@settings(max_examples=60, deadline=None)
@given(plans())
def test_any_plan_round_trips_through_json(plan):
    d = plan_dict(plan)
    back = Plan.from_dict(json.loads(json.dumps(d)))
    assert back.steps == plan.steps and plan_dict(back) == d
    assert (back.check is None) == (plan.check is None or not plan.check.sequences)
