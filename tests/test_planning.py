"""Steps IX-X and the exact planner against brute force on small random maps."""

import itertools
import json

import numpy as np
import pytest
import yaml

from rcdpr.planning import costs as C
from rcdpr.planning.steps import ExitPointChange
from rcdpr.cli import main
from rcdpr.errors import PlanningError, ProblemError
from rcdpr.mapping.fmap import FeasibilityMap
from rcdpr.io.plan_io import load_map, read_plan, save_map, write_plan
from rcdpr.planning.graph import build_graph
from rcdpr.planning import (SwitchStructure, exact_dp, exact_dp_reference, plan, plan_exact,
                            plan_paper, transition_dense)
from rcdpr.planning.exact import _dp_solve
from rcdpr.planning.paper import _dag_shortest, _dag_shortest_reference
from rcdpr.planning.selection import select_configurations
from rcdpr.planning.settings import PlanSettings
from test_selection import FIG7


class StubConfigurations:
    """Duck-typed stand-in for rcdpr.model.ConfigurationSet."""

    parameter_names = ("v1", "v2")

    def __init__(self, exit_points):
        self._ep = np.asarray(exit_points, float)

    def exit_points(self, indices=None):
        return self._ep if indices is None else self._ep[np.asarray(indices)]

    def parameters(self, index):
        return {"v1": float(index), "v2": -float(index)}


def random_case(seed, n_c=None, n_p=None, m=3):
    rng = np.random.default_rng(seed)
    n_c = n_c or int(rng.integers(2, 5))
    n_p = n_p or int(rng.integers(3, 8))
    f = rng.random((n_c, n_p)) < rng.uniform(0.5, 0.95)
    # make the cleaned map cover the path: one configuration feasible on two halves
    f[rng.integers(n_c), : n_p // 2 + 1] = True
    f[rng.integers(n_c), n_p // 2 - 1:] = True
    s = np.where(f, rng.uniform(1, 10, f.shape), -np.inf)
    t = np.where(f, rng.uniform(100, 200, f.shape), np.nan)
    d = np.where(f, rng.uniform(1e-4, 3e-4, f.shape), np.nan)
    fm = FeasibilityMap(f, s, t, d, (~f).astype(np.uint8))
    ep = rng.integers(0, 2, (n_c, m, 3)).astype(float)   # coarse grid: shared exit points
    return fm, StubConfigurations(ep)


def brute_force(fm, cs, h1=2, allowed=None):
    """Every admissible assignment: F at every point, both feasible at a switch point."""
    sel = select_configurations(fm, h1, 0.0)
    f = sel.feasible
    cfg = np.arange(fm.n_configs) if allowed is None else np.asarray(allowed)
    n_p = fm.n_points
    A = np.array(list(itertools.product(cfg, repeat=n_p)))
    q = np.arange(n_p)
    ok = f[A, q].all(axis=1)
    sw = A[:, 1:] != A[:, :-1]
    ok &= ~(sw & ~f[A[:, :-1], q[1:]]).any(axis=1)
    A = A[ok]
    g = C.exit_point_groups(cs.exit_points(np.arange(fm.n_configs)))
    mu1 = (g[A[:, 1:]] != g[A[:, :-1]]).sum(axis=(1, 2))
    nrec = ((g[A[:, 1:]] != g[A[:, :-1]]).any(axis=2)).sum(axis=1)
    mu2 = fm.capacity_margin[A, q].mean(axis=1)
    mu3 = fm.position_error[A, q].mean(axis=1)
    mu4 = fm.tension_norm[A, q].mean(axis=1)
    mu5 = fm.tension_norm[A, q].std(axis=1)
    return {"A": A, "mu1": mu1, "mu2": mu2, "mu3": mu3, "mu4": mu4, "mu5": mu5, "nrec": nrec}


def best(bf, obj, mask=None):
    mask = np.ones(len(bf["A"]), bool) if mask is None else mask
    if obj == "mu2":
        return bf["mu2"][mask].max()
    if obj == "lex:mu1,mu2":
        m1 = bf["mu1"][mask].min()
        return (m1, bf["mu2"][mask & (bf["mu1"] == m1)].max())
    if obj == "weighted:mu1=1,mu4=0.01":
        return (bf["mu1"] + 0.01 * bf["mu4"])[mask].min()
    return bf[obj][mask].min()


def value(p, obj):
    c = p.costs
    if obj == "lex:mu1,mu2":
        return (c["mu1"], c["mu2"])
    if obj == "weighted:mu1=1,mu4=0.01":
        return c["mu1"] + 0.01 * c["mu4"]
    return c[obj]


def check_plan(p, fm, cs, h1=2):
    f = select_configurations(fm, h1, 0.0).feasible
    a = p.assignment
    q = np.arange(len(a))
    assert f[a, q].all()                                  # feasible at every point
    sw = np.flatnonzero(a[1:] != a[:-1]) + 1
    assert f[a[sw - 1], sw].all()                         # both feasible at the switch point
    ep = cs.exit_points(np.arange(fm.n_configs))
    moved = sum(int((np.abs(ep[a[i]] - ep[a[i - 1]]) > 0).any(axis=1).sum()) for i in sw)
    assert p.costs["mu1"] == moved                        # mu1 = exit points that really move
    assert sum(len(s.changes) for s in p.steps) == moved
    assert [(s.first, s.last) for s in p.steps] == [
        (s, e) for _, s, e in C.segments(a)]


OBJECTIVES = ["mu1", "mu2", "mu3", "mu4", "lex:mu1,mu2", "weighted:mu1=1,mu4=0.01"]


@pytest.mark.parametrize("seed", range(30))
def test_exact_equals_unrestricted_brute_force(seed):
    fm, cs = random_case(seed)
    bf = brute_force(fm, cs)
    for obj in OBJECTIVES:
        p = plan_exact(fm, obj, cs, h1=2, h2=0.0)
        check_plan(p, fm, cs)
        np.testing.assert_allclose(value(p, obj), best(bf, obj), rtol=1e-9, atol=1e-12)


def graph_paths(g):
    """All N0 -> Ne arc sequences by depth-first search."""
    out_arcs = {}
    for a, s in enumerate(g.arc_src):
        out_arcs.setdefault(int(s), []).append(a)
    stack, paths = [(0, [])], []
    while stack:
        node, path = stack.pop()
        if node == g.n_nodes - 1:
            paths.append(path)
            continue
        for a in out_arcs.get(node, []):
            stack.append((int(g.arc_dst[a]), path + [a]))
    return paths


@pytest.mark.parametrize("seed", range(30))
def test_paper_planner_equals_brute_force_on_its_graph(seed):
    fm, cs = random_case(seed)
    for obj in OBJECTIVES + ["mu5"]:
        p = plan_paper(fm, obj, cs, h1=2, h2=0.0)
        check_plan(p, fm, cs)
        g = p._graph
        vals = []
        for path in graph_paths(g):
            a = np.full(fm.n_points, -1)
            for arc in path:
                if g.arc_config[arc] >= 0:
                    a[g.arc_start[arc]: g.arc_stop[arc]] = g.configs[g.arc_config[arc]]
            assert (a >= 0).all()
            c = C.plan_costs(fm, a, C.exit_point_groups(cs.exit_points(np.arange(fm.n_configs))))
            c["mu5_paper"] = C.mu5_paper(fm, a)
            fake = type("P", (), {"costs": c})
            vals.append(c["mu5_paper"] if obj == "mu5" else value(fake, obj))
        want = max(vals) if obj in ("mu2",) else (
            max(vals, key=lambda v: (-v[0], v[1])) if obj.startswith("lex") else min(vals))
        got = p.costs["mu5_paper"] if obj == "mu5" else value(p, obj)
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("seed", range(30))
def test_exact_never_worse_than_paper(seed):
    fm, cs = random_case(seed + 100, n_c=4, n_p=7)
    for obj in OBJECTIVES + ["mu5"]:
        pe = plan_exact(fm, obj, cs, h1=2, h2=0.0)
        pp = plan_paper(fm, obj, cs, h1=2, h2=0.0)
        ve, vp = value(pe, obj), value(pp, obj)
        if obj == "mu2":
            assert ve >= vp - 1e-9
        elif obj.startswith("lex"):
            assert ve[0] < vp[0] or (ve[0] == vp[0] and ve[1] >= vp[1] - 1e-9)
        elif obj == "mu5":   # parametric search: variance within the certified gap
            assert ve ** 2 <= vp ** 2 + pe.meta["mu5_variance_gap_bound"] + 1e-9
        else:
            assert ve <= vp + 1e-9


@pytest.mark.parametrize("seed", range(12))
def test_exact_mu5_within_certified_gap_of_brute_force(seed):
    fm, cs = random_case(seed + 200)
    bf = brute_force(fm, cs)
    p = plan_exact(fm, "mu5", cs, h1=2, h2=0.0)
    check_plan(p, fm, cs)
    assert p.costs["mu5"] >= bf["mu5"].min() - 1e-9
    assert p.costs["mu5"] ** 2 <= bf["mu5"].min() ** 2 + p.meta["mu5_variance_gap_bound"] + 1e-9


@pytest.mark.parametrize("seed", range(20))
@pytest.mark.parametrize("kind", ["changes", "reconfigurations"])
def test_budgets_vs_brute_force(seed, kind):
    fm, cs = random_case(seed + 300)
    bf = brute_force(fm, cs)
    used = bf["mu1"] if kind == "changes" else bf["nrec"]
    b_min = int(used.min())
    for R in range(b_min, b_min + 3):
        for obj in ("mu2", "mu4"):
            p = plan_exact(fm, obj, cs, h1=2, h2=0.0, budget=R, budget_kind=kind)
            check_plan(p, fm, cs)
            assert (p.costs["mu1"] if kind == "changes" else p.costs["n_reconfigurations"]) <= R
            np.testing.assert_allclose(value(p, obj), best(bf, obj, used <= R), rtol=1e-9)
            pp = plan_paper(fm, obj, cs, h1=2, h2=0.0, budget=R + 2, budget_kind=kind)
            assert (pp.costs["mu1"] if kind == "changes"
                    else pp.costs["n_reconfigurations"]) <= R + 2
            check_plan(pp, fm, cs)
    if b_min > 0:
        with pytest.raises(PlanningError):
            plan_exact(fm, "mu2", cs, h1=2, h2=0.0, budget=b_min - 1, budget_kind=kind)


def test_tradeoff_curve_monotone():
    fm, cs = random_case(7, n_c=4, n_p=7)
    bf = brute_force(fm, cs)
    b_min = int(bf["mu1"].min())
    p = plan_exact(fm, "mu2", cs, h1=2, h2=0.0, budget=b_min, tradeoff_extra=3)
    curve = [t["mu2"] for t in p.tradeoff]
    assert p.tradeoff[0]["budget"] == b_min
    assert all(b >= a - 1e-12 for a, b in zip(curve, curve[1:]))
    for t in p.tradeoff:
        np.testing.assert_allclose(t["mu2"], bf["mu2"][bf["mu1"] <= t["budget"]].max())


@pytest.mark.parametrize("seed", range(10))
@pytest.mark.parametrize("kind", [None, "changes", "reconfigurations"])
def test_switch_structure_matches_dense(seed, kind):
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(1, 30)), int(rng.integers(1, 5))
    g = rng.integers(0, 3, (n, m))
    L = 1 if kind is None else int(rng.integers(1, 6))
    W = rng.uniform(0, 5, (L, n))
    W[rng.random((L, n)) < 0.2] = np.inf
    W = np.minimum.accumulate(W, axis=0)                 # "at most b" layers are monotone
    lam = float(rng.uniform(0, 2))
    got = SwitchStructure(g).transition(W, lam, kind)
    want = transition_dense(W, C.switch_matrix(g), lam, kind)
    np.testing.assert_allclose(got, want)


def test_fig7_example_plan():
    ep = np.zeros((4, 2, 3))
    ep[2, 0] = [1, 0, 0]                                   # C3 differs from C2 in cable 0
    cs = StubConfigurations(ep)
    fm = FeasibilityMap.from_feasible(FIG7)
    p = plan(fm, cs, PlanSettings("mu1", "paper", h1=3, h2=0.4))
    assert [s.config for s in p.steps] == [1, 2]
    assert p.costs["mu1"] == 1 and p.steps[1].changes == (
        ExitPointChange(0, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0)),)
    assert p.graph["n_nodes"] == 6 and p.steps[0].parameters == {"v1": 1.0, "v2": -1.0}


def test_plan_takes_exit_points_alone_and_records_its_settings():
    fm, cs = random_case(4, n_c=4, n_p=12)
    for s in (PlanSettings("lex:mu1,mu2", "exact", h1=2, h2=0.0),
              PlanSettings("mu1", "paper", h1=2, h2=0.0, budget=3)):
        a = plan(fm, cs, s)
        b = plan(fm, cs.exit_points(), s)                    # (n_C, m, 3) array
        np.testing.assert_array_equal(a.assignment, b.assignment)
        assert a.costs == b.costs and a.settings is s and b.settings is s
        assert [st.changes for st in a.steps] == [st.changes for st in b.steps]
        assert b.steps[0].parameters == {} and a.steps[0].parameters
        assert (a.planner, a.objective, a.budget) == (s.planner, s.objective, s.budget)


def test_plan_io_round_trip(tmp_path):
    fm, cs = random_case(3, n_c=4, n_p=7)
    p = plan_exact(fm, "lex:mu1,mu2", cs, h1=2, h2=0.0)
    paths = write_plan(p, tmp_path)
    d = read_plan(paths["json"])
    assert d["assignment"] == p.assignment.tolist()
    assert read_plan(paths["yaml"]) == d
    assert d["costs"]["mu1"] == p.costs["mu1"]
    save_map(tmp_path / "m.npz", fm, cs)
    fm2, cs2 = load_map(tmp_path / "m.npz")
    np.testing.assert_array_equal(fm2.feasible, fm.feasible)
    np.testing.assert_array_equal(cs2.exit_points(), cs.exit_points())
    assert cs2.parameters(2) == cs.parameters(2)


def test_cli_plan_with_map(tmp_path, capsys):
    fm, cs = random_case(5, n_c=4, n_p=40)
    save_map(tmp_path / "m.npz", fm, cs)
    out = tmp_path / "out"
    rc = main(["plan", "--map", str(tmp_path / "m.npz"), "--cost", "weighted:mu1=1,mu4=0.01",
               "--planner", "exact", "--h1", "2", "--h2", "0", "--out", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "mu1 [-]" in text and "step" in text
    d = json.loads((out / "plan.json").read_text())
    assert len(d["assignment"]) == 40
    assert yaml.safe_load((out / "plan.yaml").read_text())["assignment"] == d["assignment"]
    assert (out / "plan.png").stat().st_size > 1000


@pytest.mark.parametrize("argv, field", [
    (["--cost", "mu9"], "objective"), (["--objective", "mu0"], "objective"),
    (["--h2", "1.5"], "h2"), (["--h2", "-0.1"], "h2"),
    (["--budget", "-1"], "budget"), (["--h1", "0"], "h1"), (["--planner", "x"], "planner"),
    (["--budget-kind", "x"], "budget_kind")])
def test_cli_bad_input(tmp_path, capsys, argv, field):
    fm, cs = random_case(5, n_c=4, n_p=10)
    save_map(tmp_path / "m.npz", fm, cs)
    assert main(["plan", "--map", str(tmp_path / "m.npz")] + argv) == 2
    assert f"error: {field}:" in capsys.readouterr().err


def test_cli_missing_map(tmp_path, capsys):
    assert main(["plan", "--map", str(tmp_path / "none.npz")]) == 2
    assert "error: map:" in capsys.readouterr().err


@pytest.mark.parametrize("text", ["", "mu0", "lex:mu2,mu1", "lex:mu1,mu1", "lex:mu1,mu2,mu3",
                                  "weighted:mu1", "weighted:mu1=-1", "weighted:mu1=x",
                                  "weighted:mu1=1,mu1=2", 3])
def test_bad_objective(text):
    with pytest.raises(ProblemError) as e:
        C.parse_objective(text)
    assert e.value.field == "cost"


def test_bad_planner_inputs():
    fm, cs = random_case(1)
    for kw, field in [({"budget": -1}, "budget"), ({"budget": 1.5}, "budget"),
                      ({"budget_kind": "x"}, "budget_kind"), ({"planner": "x"}, "planner")]:
        with pytest.raises(ProblemError) as e:
            plan(fm, cs, PlanSettings("mu2", **{"h1": 2, "h2": 0.0, **kw}))
        assert e.value.field == field
    with pytest.raises(ProblemError) as e:
        plan(fm, None, PlanSettings("mu1", "exact", h1=2, h2=0.0))   # mu1 needs exit points
    assert e.value.field == "configurations"
    with pytest.raises(ProblemError) as e:
        plan(fm, cs, {"objective": "mu2"})                      # not a PlanSettings
    assert e.value.field == "settings"
    with pytest.raises(ProblemError) as e:
        plan(fm, np.zeros((fm.n_configs, 3)), PlanSettings("mu2", h1=2, h2=0.0))
    assert e.value.field == "configurations"
    with pytest.raises(ProblemError) as e:
        plan_exact(fm, "weighted:mu5=1,mu1=1", cs, h1=2, h2=0.0)
    assert e.value.field == "cost"
    bad = FeasibilityMap(fm.feasible, fm.capacity_margin, fm.tension_norm.copy(),
                         fm.position_error, fm.failed)
    j, i = np.argwhere(fm.feasible)[0]
    bad.tension_norm[j, i] = np.nan
    with pytest.raises(ProblemError) as e:
        plan_exact(bad, "mu4", cs, h1=1, h2=0.0)
    assert e.value.field.startswith("fmap.tension_norm[")
    for name in ("mu1", "mu5", "mu6"):                        # no per-point weight
        with pytest.raises(ProblemError) as e:
            C.point_cost(fm, np.arange(fm.n_configs), fm.feasible, name)
        assert e.value.field == "cost"


def test_uncovered_path_raises_planning_error():
    f = np.zeros((2, 10), bool)
    f[0, :4] = True
    f[1, 6:] = True
    fm = FeasibilityMap.from_feasible(f)
    cs = StubConfigurations(np.zeros((2, 2, 3)))
    for pl in ("paper", "exact"):
        with pytest.raises(PlanningError, match=r"path points \(0-based\) 4-5:"):
            plan(fm, cs, PlanSettings("mu2", pl, h1=2, h2=0.0))


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("kind", [None, "changes", "reconfigurations"])
def test_compiled_dp_matches_numpy_reference(seed, kind):
    """The numba DP (all layers, optional checkpointing) = the plain-numpy exact_dp_reference."""
    rng = np.random.default_rng(seed + 500)
    n, n_p, m = int(rng.integers(1, 25)), int(rng.integers(1, 30)), int(rng.integers(1, 5))
    g = rng.integers(0, 3, (n, m))
    f = rng.random((n, n_p)) < 0.7
    f[rng.integers(n)] = True                            # always one admissible plan
    cost = rng.uniform(0, 3, (n, n_p))
    lam = float(rng.choice([0.0, rng.uniform(0, 2)]))
    budget = None if kind is None else int(rng.integers(0, 6))
    st = SwitchStructure(g)
    want, a_ref = exact_dp_reference(cost, f, st, lam, budget, kind or "changes")
    got, a = exact_dp(cost, f, st, lam, budget, kind or "changes")
    np.testing.assert_array_equal(got, want)
    L = len(want)
    for max_bytes in (None, 8 * L * n * 2, 8 * L * n * 3):   # all rows / checkpoints
        vals, plans = _dp_solve(cost, f, st, lam, L, kind, range(L), max_bytes=max_bytes)
        np.testing.assert_array_equal(vals, want)
        assert sorted(plans) == [b for b in range(L) if np.isfinite(want[b])]
        sw = C.switch_matrix(g)
        for b, a in plans.items():                       # each plan achieves its layer's value
            q = np.arange(n_p)
            assert f[a, q].all() and f[a[:-1], q[1:]][a[1:] != a[:-1]].all()
            s = sw[a[:-1], a[1:]]
            used = 0 if kind is None else (s.sum() if kind == "changes" else (s > 0).sum())
            assert used <= b
            np.testing.assert_allclose(cost[a, q].sum() + lam * s.sum(), want[b], rtol=1e-12)


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("kind", ["changes", "reconfigurations"])
def test_one_pass_tradeoff_equals_separate_budgeted_runs(seed, kind):
    fm, cs = random_case(seed + 400, n_c=4, n_p=7)
    for obj in ("mu2", "weighted:mu1=0.5,mu4=0.01"):
        b_min = None
        for R in range(0, 8):
            try:
                plan_exact(fm, obj, cs, h1=2, h2=0.0, budget=R, budget_kind=kind,
                           tradeoff_extra=0)
                b_min = R
                break
            except PlanningError:
                continue
        assert b_min is not None
        p = plan_exact(fm, obj, cs, h1=2, h2=0.0, budget=b_min, budget_kind=kind,
                       tradeoff_extra=5)
        assert [t["budget"] for t in p.tradeoff] == list(range(b_min, b_min + 6))
        for t in p.tradeoff:
            q = plan_exact(fm, obj, cs, h1=2, h2=0.0, budget=t["budget"], budget_kind=kind,
                           tradeoff_extra=0)
            np.testing.assert_allclose(t["objective_value"], q.objective_value, rtol=1e-12)
            assert t["costs"]["mu1" if kind == "changes" else "n_reconfigurations"] <= \
                t["budget"]
            c, cq = t["costs"], q.costs                      # the layer's plan is optimal too
            if obj == "mu2":
                np.testing.assert_allclose(c["mu2"], cq["mu2"], rtol=1e-12)
                np.testing.assert_allclose(t["mu2"], cq["mu2"], rtol=1e-12)
            else:
                np.testing.assert_allclose(0.5 * c["mu1"] + 0.01 * c["mu4"],
                                           0.5 * cq["mu1"] + 0.01 * cq["mu4"], rtol=1e-12)
        np.testing.assert_allclose(p.objective_value, p.tradeoff[0]["objective_value"])


@pytest.mark.parametrize("seed", range(20))
def test_compiled_dag_search_matches_numpy_reference(seed):
    """_dag_shortest (one push pass, compiled) = _dag_shortest_reference (pull by levels):
    the same values per layer and the same path (first arc on ties), also for arcs given in a
    shuffled order."""
    rng = np.random.default_rng(seed + 600)
    f = select_configurations(FeasibilityMap.from_feasible(
        rng.random((int(rng.integers(2, 7)), int(rng.integers(3, 40)))) < 0.8), 2, 0.0).feasible
    g = build_graph(f)
    w = rng.integers(0, 4, g.n_arcs).astype(float)       # integer weights: many ties
    use = rng.integers(0, 3, g.n_arcs)
    for L in (1, 4):
        u = use if L > 1 else np.zeros_like(use)
        v1, p1 = _dag_shortest(g, w, u if L > 1 else None, L)   # None: no budget use
        v2, p2 = _dag_shortest_reference(g, w, u, L)
        np.testing.assert_array_equal(v1, v2)
        if L > 1:                                        # narrow integer budget use (int8)
            v4, p4 = _dag_shortest(g, w, u.astype(np.int8), L)
            np.testing.assert_array_equal(v4, v2)
            assert p4 == p2
        if p2 is None:
            assert p1 is None
            continue
        assert sum(w[a] for a in p1) == v2[-1] and sum(u[a] for a in p1) <= L - 1
        assert p1 == p2
        perm = rng.permutation(g.n_arcs)                 # unsorted arcs: sorted internally
        h = type(g)(**{**g.__dict__, "arc_src": g.arc_src[perm], "arc_dst": g.arc_dst[perm],
                       "arc_config": g.arc_config[perm], "arc_start": g.arc_start[perm],
                       "arc_stop": g.arc_stop[perm]})
        v3, p3 = _dag_shortest(h, w[perm], u[perm], L)
        np.testing.assert_array_equal(v3, v2)
        assert sum(w[perm][a] for a in p3) == v2[-1]


def test_exact_planner_names_the_missing_handover():
    """Two runs that meet end to end (no common point) cover the path but admit no plan."""
    from rcdpr.planning import plan_exact

    f = np.zeros((2, 8), bool)
    f[0, :4] = True
    f[1, 4:] = True
    fmap = FeasibilityMap.from_feasible(f)
    for cost in ("mu2", "mu5"):
        with pytest.raises(PlanningError, match="Corollary 2"):
            plan_exact(fmap, cost, h1=1, h2=0.0)


def test_exit_point_changes_agree_with_groups_at_rounding_boundaries():
    """mu1 of a switch and the exit-point groups use one notion of 'same position'."""
    rng = np.random.default_rng(11)
    atol = 1e-9
    base = rng.uniform(-2, 2, (1, 8, 3))
    # perturbations straddling the rounding grid of atol
    jitter = rng.choice([0.0, 0.49e-9, 0.51e-9, 2e-9], size=(40, 8, 3))
    ep = np.round(base / atol) * atol + jitter
    g = C.exit_point_groups(ep, atol)
    for a in range(len(ep)):
        for b in range(len(ep)):
            assert C.exit_point_changes(ep[a], ep[b], atol) == int((g[a] != g[b]).sum())
