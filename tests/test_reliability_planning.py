"""The exact planner's memory is bounded whatever the budget.

Before: ``rcdpr plan tubular-inner --planner exact --h1 5 --h2 0.05 --budget 1000000`` allocated
one DP layer per budget unit (7 GiB for 10^6, killed at 24 GB over ROS), and
``--budget 99999999999999999999`` ended in ``ValueError: Maximum allowed dimension exceeded``.
A budget no plan can use up is the unbudgeted problem: the planner clamps it (to the most any
plan can use, then to what the unbudgeted optimum uses) and the answer is the same as the
brute force's over every plan.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from rcdpr.cli import main
from rcdpr.io.plan_io import save_map
from rcdpr.errors import PlanningError
from rcdpr.planning import exact, paper, plan_exact, plan_paper
from test_planning import best, brute_force, check_plan, random_case, value

HUGE = 99999999999999999999


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("kind", ["changes", "reconfigurations"])
@pytest.mark.parametrize("obj", ["mu1", "mu2", "mu4", "lex:mu1,mu4"])
def test_huge_budget_is_the_unbudgeted_problem(seed, kind, obj):
    fm, cs = random_case(seed + 900)
    bf = brute_force(fm, cs)
    p = plan_exact(fm, obj, cs, h1=2, h2=0.0, budget=HUGE, budget_kind=kind)
    check_plan(p, fm, cs)
    if obj.startswith("lex"):
        np.testing.assert_allclose(p.costs["mu1"], bf["mu1"].min())
    else:
        np.testing.assert_allclose(value(p, obj), best(bf, obj), rtol=1e-9)
    assert p.budget == HUGE and p.meta["budget_clamped_to"] < HUGE
    free = plan_exact(fm, obj, cs, h1=2, h2=0.0)
    np.testing.assert_allclose(p.objective_value, free.objective_value, rtol=1e-12)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("kind", ["changes", "reconfigurations"])
def test_clamping_to_the_unbudgeted_use_keeps_every_budget_exact(seed, kind, monkeypatch):
    """Force the second clamp (to the unbudgeted plan's own use) on every budget: each result
    still equals the brute force restricted to that budget."""
    monkeypatch.setattr(exact, "SMALL_BUDGET", 0)
    fm, cs = random_case(seed + 950)
    bf = brute_force(fm, cs)
    used = bf["mu1"] if kind == "changes" else bf["nrec"]
    top = exact.useful_budget(fm.n_points, 3, kind)
    for R in range(int(used.min()), top + 3):
        for obj in ("mu2", "mu4"):
            p = plan_exact(fm, obj, cs, h1=2, h2=0.0, budget=R, budget_kind=kind)
            np.testing.assert_allclose(value(p, obj), best(bf, obj, used <= R), rtol=1e-9)
            assert (p.costs["mu1"] if kind == "changes" else p.costs["n_reconfigurations"]) <= R


def test_useful_budget_and_budget_used():
    assert exact.useful_budget(500, 8, "changes") == 499 * 8
    assert exact.useful_budget(500, 8, "reconfigurations") == 499
    assert exact.useful_budget(1, 8, "changes") == 0
    g = np.array([[0, 0], [0, 1], [1, 1]])                  # 3 configurations, 2 cables
    a = np.array([0, 0, 1, 2, 2, 0])                        # changes 1, 1, 2; switches 3
    assert exact.budget_used(g, a, "changes") == 4
    assert exact.budget_used(g, a, "reconfigurations") == 3


def test_mu5_with_a_huge_budget():
    fm, cs = random_case(3)
    p = plan_exact(fm, "mu5", cs, h1=2, h2=0.0, budget=HUGE)
    q = plan_exact(fm, "mu5", cs, h1=2, h2=0.0)
    np.testing.assert_allclose(p.objective_value, q.objective_value, rtol=1e-12)


@pytest.mark.parametrize("budget", ["1000000", "100000000", str(HUGE)])
def test_cli_huge_budget_answers(tmp_path, capsys, budget):
    fm, cs = random_case(5, n_c=4, n_p=40)
    save_map(tmp_path / "m.npz", fm, cs)
    rc = main(["plan", "--map", str(tmp_path / "m.npz"), "--planner", "exact", "--h1", "2",
               "--h2", "0", "--budget", budget, "--out", str(tmp_path / "out")])
    assert rc == 0, capsys.readouterr().err
    d = json.loads((tmp_path / "out" / "plan.json").read_text())
    assert len(d["assignment"]) == 40


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("kind", ["changes", "reconfigurations"])
def test_paper_planner_huge_budget_and_clamp(seed, kind, monkeypatch):
    """The paper planner: a huge budget gives the unbudgeted value (it asked for 1e20 DAG
    layers before); with the clamp forced on every budget, each value is the unclamped one."""
    fm, cs = random_case(seed + 970)
    for obj in ("mu2", "mu4", "mu1"):
        free = plan_paper(fm, obj, cs, h1=2, h2=0.0)
        p = plan_paper(fm, obj, cs, h1=2, h2=0.0, budget=HUGE, budget_kind=kind)
        np.testing.assert_allclose(p.objective_value, free.objective_value, rtol=1e-12)
        top = exact.useful_budget(fm.n_points, 3, kind) + 2
        want = [plan_paper(fm, obj, cs, h1=2, h2=0.0, budget=R, budget_kind=kind).objective_value
                for R in range(top)
                if _ok(fm, obj, cs, R, kind)]
        monkeypatch.setattr(paper, "SMALL_BUDGET", 0)
        got = [plan_paper(fm, obj, cs, h1=2, h2=0.0, budget=R, budget_kind=kind).objective_value
               for R in range(top)
               if _ok(fm, obj, cs, R, kind)]
        monkeypatch.setattr(paper, "SMALL_BUDGET", exact.SMALL_BUDGET)
        np.testing.assert_allclose(got, want, rtol=1e-12)


def _ok(fm, obj, cs, R, kind):
    try:
        plan_paper(fm, obj, cs, h1=2, h2=0.0, budget=R, budget_kind=kind)
    except PlanningError:
        return False
    return True


def test_exact_planner_over_the_memory_budget_is_refused(monkeypatch):
    """The DP's rows and checkpoints are estimated first and refused above the memory budget
    (AdmissionError naming the budget), never allocated until the kernel kills the process."""
    from rcdpr import admission

    from rcdpr.planning.selection import select_configurations

    fm, cs = random_case(5, n_c=4, n_p=40)
    sel = select_configurations(fm, 2, 0.0)       # Step VII has its own estimate: done before
    monkeypatch.setenv(admission.MEMORY_ENV, "100")           # 100 bytes
    with pytest.raises(admission.AdmissionError) as info:
        plan_exact(fm, "mu2", cs, h1=2, h2=0.0, budget=5, selection=sel)
    assert info.value.field == "budget" and "the exact planner" in info.value.problem
    monkeypatch.setenv(admission.MEMORY_ENV, "1G")
    plan_exact(fm, "mu2", cs, h1=2, h2=0.0, budget=5)
