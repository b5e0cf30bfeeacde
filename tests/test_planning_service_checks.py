"""PlanningService with the plan checks (``verify_refine``): every plan is checked
once, carries its sequences and verification, and a plan violated between its path points is
refused unless the request allows it."""

import threading

import numpy as np
import pytest
from maputil import outer_case_data, PLAN_VALUES

from rcdpr.execution.check import check_plan
from rcdpr.mapping.engine import compute_map
from rcdpr.model import parse_problem
from rcdpr.app.planning import Known, PlanningService
from rcdpr.planning.settings import PlanSettings
from rcdpr.planning.verify import PlanViolationError

SETTINGS = PlanSettings(planner="exact", h1=10, h2=0.05)


def known_of(extra_objects=()):
    data, src = outer_case_data(PLAN_VALUES)
    data["environment"]["objects"] += list(extra_objects)
    p = parse_problem(data, base_dir=src.parent, source=src)
    return Known(p, p.discretized_path(), "k" * 63 + str(len(extra_objects)))


class CountingCheck:
    """check_plan, counting its calls (the service calls it from its module)."""

    def __init__(self):
        self.calls = 0
        self.lock = threading.Lock()

    def __call__(self, *args, **kw):
        with self.lock:
            self.calls += 1
        return check_plan(*args, **kw)


@pytest.fixture
def counted(monkeypatch):
    check = CountingCheck()
    monkeypatch.setattr("rcdpr.execution.check.check_plan", check)
    return check


@pytest.fixture(scope="module")
def clean():
    k = known_of()
    return k, compute_map(k.problem)


def serve(service, known, fmap, **kw):
    service._known.put(known.key, known)
    service._maps.put(known.key, fmap)
    return service.serve(SETTINGS, map_id=known.key, **kw)


def test_every_plan_is_checked_once_and_carries_the_check(clean, counted):
    known, fmap = clean
    check = counted
    service = PlanningService(lambda *a: fmap, verify_refine=10)
    out = [serve(service, known, fmap) for _ in range(3)]
    assert check.calls == 1
    s = out[0]
    assert s.check is not None and s.check.ok and all(o.plan is s.plan for o in out)
    assert s.plan.check is s.check and s.plan.to_dict()["meta"]["verification"]["ok"] is True
    assert len(s.check.sequences) == len(s.plan.steps) - 1
    for k, st in enumerate(s.plan.steps[1:], 1):
        assert list(s.check.sequence_of(k).order) == [c.cable for c in st.changes]
    plain = serve(PlanningService(lambda *a: fmap), known, fmap)
    assert plain.check is None and plain.plan.check is None
    assert "verification" not in plain.plan.to_dict()["meta"]


def test_violated_plan_is_refused_unless_allowed(clean):
    known0, fmap0 = clean
    plan0 = serve(PlanningService(lambda *a: fmap0), known0, fmap0).plan
    i = 420                                   # inside the last step of the plan
    path = known0.path
    c = int(plan0.assignment[i])
    t = 0.5 * (path.positions[i] + path.positions[i + 1])
    a = known0.problem.configurations().exit_points(np.array([c]))[0, 2]
    b = t + path.rotations[i] @ known0.problem.robot.anchors[2]
    known = known_of([{"type": "sphere", "name": "probe", "radius": 0.01,
                       "center": [float(x) for x in (a + b) / 2]}])
    fmap = compute_map(known.problem)
    service = PlanningService(lambda *a: fmap, verify_refine=10)
    with pytest.raises(PlanViolationError, match=f"interval {i} "):
        serve(service, known, fmap)
    s = serve(service, known, fmap, allow_violations=True)
    assert not s.check.ok and s.plan.check.verification.ok is False
    np.testing.assert_array_equal(s.plan.assignment, plan0.assignment)


# ------------------------------------------------------------------ the persistent plan cache
def test_a_checked_plan_is_stored_and_served_by_a_new_service(clean, tmp_path, monkeypatch):
    """The plan cache is the service's: a checked plan without a violation is stored under
    its plan key with ``describe``'s text and the map key; another service (a restart) finds
    it and serves it without the map (the same plan, settings and check); a plan with a
    violation and a service without checks store nothing."""
    import json

    import rcdpr.execution.check as check_module
    from rcdpr.app.plan_cache import PlanCache
    from rcdpr.mapping.key import jsonable

    known, fmap = clean
    cache = PlanCache(tmp_path)

    def service(**kw):
        return PlanningService(lambda *a: fmap, plan_cache=cache,
                               describe=lambda plan, check: f"{plan.planner}: {check.ok}", **kw)

    assert service(verify_refine=10).stored_plan(known.problem, SETTINGS) is None
    served = serve(service(verify_refine=10), known, fmap)
    again = service(verify_refine=10)
    entry = again.stored_plan(known.problem, SETTINGS)
    assert entry["text"] == "exact: True" and entry["map_key"] == known.key
    assert entry["plan"] == json.loads(json.dumps(jsonable(served.plan.to_dict())))
    assert again.stored_plan(known.problem, PlanSettings(planner="exact", h1=11, h2=0.05)) is None
    assert service(verify_refine=5).stored_plan(known.problem, SETTINGS) is None  # other check
    assert service().stored_plan(known.problem, SETTINGS) is None                 # no check

    def no_fetch(*a, **kw):
        raise AssertionError("a stored plan needs no map")

    restarted = PlanningService(no_fetch, plan_cache=cache, verify_refine=10)
    restarted._known.put(known.key, known)
    answer = restarted.serve(SETTINGS, map_id=known.key)
    assert restarted.n_fetches == 0 and answer.map_from_cache and answer.check.ok
    assert answer.plan.to_dict() == served.plan.to_dict() and answer.plan.settings == SETTINGS
    assert answer.check.format() == served.check.format()
    assert restarted.serve(SETTINGS, map_id=known.key).plan is answer.plan   # then in memory

    other = PlanCache(tmp_path / "violated")
    monkeypatch.setattr(check_module.PlanCheck, "ok", property(lambda self: False))
    serve(PlanningService(lambda *a: fmap, plan_cache=other, verify_refine=10), known, fmap,
          allow_violations=True)
    assert not list(other.dir.glob("*.json"))
