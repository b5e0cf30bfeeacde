"""Step VIII (paper §3.8): the reconfiguration graph against a loop transcription of
Definitions 2, 3, 5-7 (eqs. 11-12, 14-16), and the arc costs of Step IX (eqs. 17-24)."""

import networkx as nx
import numpy as np
import pytest

from rcdpr.planning import costs as C
from rcdpr.errors import ProblemError
from rcdpr.mapping.fmap import FeasibilityMap
from rcdpr.planning.graph import KIND_END, build_graph, build_graph_reference, run_end
from rcdpr.planning.selection import clean_map, select_configurations
from test_selection import FIG7


def reference_graph(f):
    """Nodes and arcs by loops over the definitions (1-based points as in the paper)."""
    n_k, n_p = f.shape
    F = lambda i, j: bool(f[j, i - 1]) if 1 <= i <= n_p else False  # noqa: E731
    nodes = {("N0",), ("Ne",)}
    for k in range(n_k):
        if F(1, k):
            nodes.add((1, None, k))
        if F(n_p, k):
            nodes.add((n_p, k, "e"))
    for i in range(2, n_p):
        for j in range(n_k):
            nft = F(i, j) and not F(i + 1, j) and F(i - 1, j)           # eq. 12
            pft = F(i, j) and not F(i - 1, j) and F(i + 1, j)           # eq. 11
            for k in range(n_k):
                if nft and F(i, k) and F(i + 1, k):                      # eq. 15
                    nodes.add((i, j, k))
                if pft and F(i, k) and F(i - 1, k):                      # eq. 16
                    nodes.add((i, k, j))
    real = [n for n in nodes if len(n) == 3]
    arcs = set()
    for a in real:
        if a[2] == "e":
            arcs.add((a, ("Ne",)))
        if a[1] is None:
            arcs.add((("N0",), a))
        for b in real:
            if b[1] is None or a[2] == "e":
                continue
            ok_i = b[0] > a[0] or (b[2] == "e" and b[0] >= a[0])
            if ok_i and b[1] == a[2] and all(F(i, a[2]) for i in range(a[0], b[0] + 1)):  # eq. 14
                arcs.add((a, b))
    return nodes, arcs


def our_sets(g):
    def key(n):
        kind = g.node_kind[n]
        if kind == 0:
            return ("N0",)
        if kind == 4:
            return ("Ne",)
        j = None if g.node_from[n] < 0 else int(g.node_from[n])
        k = "e" if g.node_to[n] < 0 else int(g.node_to[n])
        return (int(g.node_point[n]) + 1, j, k)
    nodes = [key(n) for n in range(g.n_nodes)]
    arcs = [(key(a), key(b)) for a, b in zip(g.arc_src, g.arc_dst)]
    return nodes, arcs


def test_fig9_graph_of_the_example():
    s = select_configurations(FIG7, h1=3, h2=0.4)
    g = build_graph(s.feasible[s.graph_configs], s.graph_configs)
    labels = [g.node_label(n) for n in range(g.n_nodes)]
    assert labels == ["N0", "N1,0,2", "N6,2,3", "N7,2,3", "N10,3,e", "Ne"]
    arcs = {(labels[a], labels[b]) for a, b in zip(g.arc_src, g.arc_dst)}
    assert arcs == {("N0", "N1,0,2"), ("N1,0,2", "N6,2,3"), ("N1,0,2", "N7,2,3"),
                    ("N6,2,3", "N10,3,e"), ("N7,2,3", "N10,3,e"), ("N10,3,e", "Ne")}
    assert g.counts()["n_nodes"] == 6 and g.counts()["n_arcs"] == 6


@pytest.mark.parametrize("seed", range(30))
def test_graph_matches_definitions(seed):
    rng = np.random.default_rng(seed)
    n_k, n_p = rng.integers(1, 6), rng.integers(1, 18)
    f = clean_map(rng.random((n_k, n_p)) < rng.uniform(0.4, 0.9), int(rng.integers(1, 4)))
    g = build_graph(f)
    nodes, arcs = our_sets(g)
    ref_nodes, ref_arcs = reference_graph(f)
    assert len(nodes) == len(set(nodes)) and set(nodes) == ref_nodes
    assert len(arcs) == len(set(arcs)) and set(arcs) == ref_arcs
    # Corollary 2: both configurations feasible at the node's point
    for n in range(g.n_nodes):
        i = g.node_point[n]
        for c in (g.node_from[n], g.node_to[n]):
            if c >= 0 and 0 <= i:
                assert f[c, i]
    assert (g.arc_src < g.arc_dst).all()            # node order is topological
    assert nx.is_directed_acyclic_graph(g.to_networkx())
    a = g.adjacency()
    assert a.shape == (g.n_nodes, g.n_nodes) and a.nnz == g.n_arcs
    # arc covers: inside the configuration's feasible run, end arcs reach the last point
    for k, s, e, d in zip(g.arc_config, g.arc_start, g.arc_stop, g.arc_dst):
        if k >= 0:
            assert f[k, s:e].all() and e > s or (e == s == 0 and n_p == 0)
            if g.node_kind[d] == KIND_END:
                assert e == n_p


@pytest.mark.parametrize("seed", range(30))
def test_compiled_graph_equals_numpy_reference(seed):
    """build_graph (compiled arc writer) = build_graph_reference (numpy), arc for arc, and its
    arcs are sorted by source (the order the compiled search relies on)."""
    rng = np.random.default_rng(seed + 50)
    n_k, n_p = rng.integers(1, 9), rng.integers(1, 60)
    f = clean_map(rng.random((n_k, n_p)) < rng.uniform(0.4, 0.95), int(rng.integers(1, 4)))
    g, r = build_graph(f), build_graph_reference(f)
    for name in ("node_point", "node_from", "node_to", "node_kind", "arc_src", "arc_dst",
                 "arc_config", "arc_start", "arc_stop"):
        np.testing.assert_array_equal(getattr(g, name), getattr(r, name), err_msg=name)
        assert getattr(g, name).dtype == np.intp
    assert (np.diff(g.arc_src) >= 0).all()


def test_run_end():
    f = np.array([[1, 1, 0, 1, 1, 1, 0]], bool)
    assert run_end(f).tolist() == [[1, 1, -1, 5, 5, 5, -1]]


def test_arc_costs_against_loops():
    rng = np.random.default_rng(3)
    n_c, n_p = 5, 30
    f = clean_map(rng.random((n_c, n_p)) < 0.7, 2)
    s_ = np.where(f, rng.uniform(1, 9, f.shape), -np.inf)
    t_ = np.where(f, rng.uniform(100, 300, f.shape), np.nan)
    d_ = np.where(f, rng.uniform(1e-4, 2e-4, f.shape), np.nan)
    fm = FeasibilityMap(f, s_, t_, d_, (~f).astype(np.uint8))
    g = build_graph(f)
    ep = rng.integers(0, 2, (n_c, 4, 3)).astype(float)
    sw = C.switch_matrix(C.exit_point_groups(ep))
    smax = s_[f].max()
    got = {n: C.arc_cost(n, g, fm, sw) for n in C.COST_NAMES}
    for a in range(g.n_arcs):
        k, st_, en = g.arc_config[a], g.arc_start[a], g.arc_stop[a]
        if k < 0:
            assert all(got[n][a] == 0 for n in C.COST_NAMES)
            continue
        pts = range(st_, en)
        np.testing.assert_allclose(got["mu2"][a], sum(smax - s_[k, i] for i in pts) / n_p)
        np.testing.assert_allclose(got["mu3"][a], sum(d_[k, i] for i in pts) / n_p)
        np.testing.assert_allclose(got["mu4"][a], sum(t_[k, i] for i in pts) / n_p)
        x = np.array([t_[k, i] for i in pts])
        np.testing.assert_allclose(got["mu5"][a], np.sqrt(((x - x.mean()) ** 2).mean())
                                   * len(x) / n_p, atol=1e-9)
        dst = g.arc_dst[a]
        if g.node_to[dst] >= 0:
            kk = g.node_to[dst]
            assert got["mu1"][a] == sum(np.any(ep[k, c] != ep[kk, c]) for c in range(4))
        else:
            assert got["mu1"][a] == 0


def test_exit_point_changes_counts_moved_cables():
    a = np.zeros((2, 4, 3))
    b = a.copy()
    b[0, 1, 2] = 0.5
    b[1, [0, 3], 0] = 1.0
    assert C.exit_point_changes(a, b).tolist() == [1, 2]
    g = C.exit_point_groups(np.concatenate([a, b]))
    assert C.switch_matrix(g)[0, 2] == 1 and C.switch_matrix(g)[1, 3] == 2


@pytest.mark.parametrize("seed", range(10))
def test_compiled_arc_costs_equal_numpy_reference(seed):
    rng = np.random.default_rng(seed + 70)
    n_c, n_p = int(rng.integers(1, 7)), int(rng.integers(2, 50))
    f = clean_map(rng.random((n_c, n_p)) < 0.75, 2)
    fm = FeasibilityMap(f, np.where(f, rng.uniform(1, 9, f.shape), -np.inf),
                        np.where(f, rng.uniform(100, 300, f.shape), np.nan),
                        np.where(f, rng.uniform(1e-4, 2e-4, f.shape), np.nan),
                        (~f).astype(np.uint8))
    g = build_graph(f)
    sw = C.switch_matrix(C.exit_point_groups(rng.integers(0, 2, (n_c, 4, 3)).astype(float)))
    perm = rng.permutation(g.n_arcs)                     # any arc order (mu5 walk restarts)
    h = type(g)(**{**g.__dict__, **{k: getattr(g, k)[perm] for k in (
        "arc_src", "arc_dst", "arc_config", "arc_start", "arc_stop")}})
    for n in C.COST_NAMES:
        want = C.arc_cost_reference(n, g, fm, sw)
        np.testing.assert_allclose(C.arc_cost(n, g, fm, sw), want, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(C.arc_cost(n, h, fm, sw), want[perm], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("fn", [build_graph, build_graph_reference])
def test_bad_graph_input_names_the_field(fn):
    for args, field in [((np.ones(5, bool),), "feasible"),
                        ((np.ones((2, 5), bool), [0, 1, 2]), "configs")]:
        with pytest.raises(ProblemError) as e:
            fn(*args)
        assert e.value.field == field


class _Configs:
    """Two configurations of 2 cables (the minimum make_steps needs from a ConfigurationSet)."""

    def __init__(self, second):
        self.e = np.stack([np.zeros((2, 3)), np.asarray(second, float)])

    def exit_points(self, idx):
        return self.e[np.asarray(idx)]

    def parameters(self, c):
        return {"v": float(c)}


@pytest.mark.parametrize("dx", [0.4e-9, 0.6e-9, 1.4e-9, 1.6e-9, 0.25])
def test_step_changes_agree_with_mu1_at_rounding_boundaries(dx):
    # make_steps (what the executor moves) and exit_point_changes (mu1, eq. 17) apply one rule
    # (rounding to multiples of atol): they must agree on every displacement, also near atol.
    from rcdpr.planning.result import make_steps

    cfg = _Configs([[dx, 0.0, 0.0], [0.0, 0.0, 0.0]])
    steps = make_steps(np.array([0, 0, 1, 1]), cfg)
    moved = [ch.cable for ch in steps[1].changes]
    assert len(moved) == int(C.exit_point_changes(cfg.e[0], cfg.e[1]))
    assert moved == np.flatnonzero(C.moved_cables(cfg.e[0], cfg.e[1])).tolist()
