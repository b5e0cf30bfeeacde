"""Tests of the §4 analysis (casestudy.analysis) and its page (casestudy.page) on small
synthetic maps (no bundled-case map needed; bench/reproduce_section4.py runs them on the cases).

The plan-existence check is compared with brute force over all assignments and with the
exact planner; the pipeline and the markdown rendering run end to end on a small map.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from casestudy import analysis as A
from casestudy import page as section4
from rcdpr.errors import PlanningError
from rcdpr.io.plan_io import ArrayConfigurationSet
from rcdpr.mapping.fmap import FeasibilityMap
from rcdpr.planning import plan_exact
from rcdpr.planning.costs import COST_NAMES, exit_point_groups, plan_costs
from rcdpr.planning.selection import clean_map


def _admissible(f, a):
    """Corollary 2 admissibility of one assignment a (every point feasible, switch feasible)."""
    for q, c in enumerate(a):
        if not f[c, q]:
            return False
        if q and a[q - 1] != c and not f[a[q - 1], q]:
            return False
    return True


def _brute_first_blocked(f):
    n, n_p = f.shape
    for q in range(n_p):
        prefixes = itertools.product(range(n), repeat=q + 1)
        if not any(_admissible(f[:, : q + 1], a) for a in prefixes):
            return q
    return None


@given(arrays(bool, st.tuples(st.integers(1, 3), st.integers(1, 6))))
def test_first_blocked_point_equals_brute_force(f):
    assert A.first_blocked_point(f) == _brute_first_blocked(f)


def _fmap(f, seed=0):
    rng = np.random.default_rng(seed)
    shape = f.shape
    return FeasibilityMap(
        feasible=f,
        capacity_margin=np.where(f, rng.uniform(10, 100, shape), -np.inf),
        tension_norm=np.where(f, rng.uniform(100, 900, shape), np.nan),
        position_error=np.where(f, rng.uniform(1e-5, 1e-3, shape), np.nan),
        failed=np.where(f, 0, 1).astype(np.uint8))


@given(arrays(bool, st.tuples(st.integers(1, 4), st.integers(2, 12))))
def test_first_blocked_point_agrees_with_exact_planner(f):
    fm = _fmap(f)
    blocked = A.first_blocked_point(clean_map(f, 1))   # the planner works on the cleaned map
    if blocked is None:
        p = plan_exact(fm, "mu4", h1=1, h2=0.0)
        assert len(p.assignment) == f.shape[1]
    else:
        with pytest.raises(PlanningError):
            plan_exact(fm, "mu4", h1=1, h2=0.0)


def test_choose_thresholds_prefers_h1_then_h2():
    grid = [{"h1": 20, "h2": 0.25, "covered": False, "blocked_at": 0},
            {"h1": 12, "h2": 0.05, "covered": True, "blocked_at": None},
            {"h1": 12, "h2": 0.1, "covered": True, "blocked_at": 3},     # covered, no plan
            {"h1": 8, "h2": 0.2, "covered": True, "blocked_at": None}]
    assert A.choose_thresholds(grid) == (12, 0.05)
    assert A.choose_thresholds(grid[:1]) is None


def _synthetic(n_p=60, full_config=False, seed=1):
    """3 x 3 x 2 x 2 configurations, 4 cables (cable l moves with parameter l), one run each."""
    shape = (3, 3, 2, 2)
    n = int(np.prod(shape))
    par = np.stack(np.unravel_index(np.arange(n), shape), axis=1).astype(float)
    ep = np.zeros((n, 4, 3))
    for l in range(4):
        ep[:, l] = np.stack([np.cos(l) + 0.3 * par[:, l], np.sin(l) + np.zeros(n),
                             np.full(n, 3.0)], axis=1)
    a, b, c, d = par.T.astype(int)
    i = np.arange(n_p)[None, :]
    start = ((a * 13 + b * 5 + c * 3 + d * 7) % n_p)[:, None]
    length = (14 + 4 * b + 3 * d)[:, None]
    f = ((i - start) % n_p) < length
    if full_config:
        f[-1] = True
    return _fmap(f, seed), ArrayConfigurationSet(ep, ("v1", "v2", "v3", "v4"), par)


def test_pipeline_and_render_on_a_small_map(tmp_path):
    fm, cs = _synthetic()
    out = A.outer_results(fm, cs, grid_h1=(10, 5), grid_h2=(0.25, 0.1), tradeoff_extra=2,
                           log=lambda *a: None)
    assert out["chosen"] is not None
    groups = exit_point_groups(cs.exit_points())
    for mu in COST_NAMES:
        p = out["plan_objects"]["exact"][mu]
        row = out["plans"]["exact"][mu]
        ref = plan_costs(fm, p.assignment, groups)        # costs reported = costs of the plan
        assert row["mu1"] == ref["mu1"] and row["n_r"] == ref["n_reconfigurations"]
        assert row["mu4"] == pytest.approx(ref["mu4"])
        assert row["mu3_mm"] == pytest.approx(1e3 * ref["mu3"])
    for mu, tr in out["tradeoff"].items():
        rs = [r["R"] for r in tr["rows"]]
        assert rs == list(range(tr["r_min"], tr["r_min"] + 3))
        assert all(r["n_r"] <= r["R"] for r in tr["rows"])
        v = [A.criterion_value(r, mu) for r in tr["rows"]]           # more budget never hurts
        better = np.diff(v) >= -1e-9 if mu == "mu2" else np.diff(v) <= 1e-9
        assert better.all()
        # the minimum budget is minimal: one less is infeasible
        if tr["r_min"] > 0:
            with pytest.raises(PlanningError):
                plan_exact(fm, mu, cs, h1=out["chosen"][0], h2=out["chosen"][1],
                           budget=tr["r_min"] - 1, budget_kind="reconfigurations",
                           tradeoff_extra=0)
    fi, csi = _synthetic(n_p=50, full_config=True, seed=2)
    inner = A.inner_results(fi, csi, grid_h1=(10,), grid_h2=(0.25,))
    assert inner["alone"] == [fi.n_configs - 1]
    assert inner["best_per_mu"]["mu4"] == fi.n_configs - 1
    info = {"cache_hit": False, "this_run_s": 0.1, "cold_s": 0.1, "workers": 1, "metrics": "x"}
    res = {"machine": section4.machine_info(), "deep": False, "store": str(tmp_path), "date": "now",
           "command": "cmd", "map_outer": info, "map_inner": info, "outer": out, "inner": inner,
           "all_cached": False, "total_s": 1.0, "image": None}
    text = section4.render(res)
    assert "### Optimal plans (Table 2)" in text and "## Inner faces" in text
    assert f"| ours, exact planner | mu1 | **{out['plans']['exact']['mu1']['mu1']}** |" in text
