"""Step VII (paper §3.7): cleaning, filtering (eq. 13), dominance (Definition 4), covers.

The 4 x 10 map below is reconstructed from every fact the paper states about Figs. 6, 7, 9
(1-based P_i, C_j): F_{6,3} is a PFT, F_{2,3} a NFT, F_{9,1} isolated, C3 has a 2-point cluster
at P1-P2, p4 = 0.3 after cleaning, C1 is dominated by C2, C2 and C3 are dominant and cover
the path.
"""

from itertools import combinations

import numpy as np
import pytest
from hypothesis import given, strategies as st
from hypothesis.extra.numpy import arrays

from rcdpr.errors import ProblemError
from rcdpr.planning.graph import transitions
from rcdpr.planning.selection import (clean_map, dominance, enumerate_covers, feasible_fraction,
                             minimum_cover_size, point_ranges, runs, select_configurations)

FIG7 = np.array([
    [1, 1, 1, 1, 1, 0, 0, 0, 1, 0],   # C1
    [1, 1, 1, 1, 1, 1, 1, 0, 0, 0],   # C2
    [1, 1, 0, 0, 0, 1, 1, 1, 1, 1],   # C3
    [0, 0, 0, 1, 1, 1, 0, 0, 0, 0],   # C4
], dtype=bool)


def clean_reference(f, h1):
    """Loop version of Step VII(a) straight from the text."""
    out = np.array(f, dtype=bool)
    for j in range(out.shape[0]):
        i = 0
        while i < out.shape[1]:
            if out[j, i]:
                k = i
                while k < out.shape[1] and out[j, k]:
                    k += 1
                if k - i == 1 or k - i < h1:
                    out[j, i:k] = False
                i = k
            else:
                i += 1
    return out


def test_fig6_transitions_and_isolated_pose():
    pft, nft = transitions(FIG7)
    assert pft[2, 5] and FIG7[2, 4] == 0 and FIG7[2, 5] and FIG7[2, 6]     # F_{6,3} PFT
    assert nft[2, 1] and FIG7[2, 0] and not FIG7[2, 2]                     # F_{2,3} NFT
    assert FIG7[0, 8] and not FIG7[0, 7] and not FIG7[0, 9]               # F_{9,1} isolated
    assert not pft[0, 8] and not nft[0, 8]


def test_fig7a_cleaning_h1_3():
    c = clean_map(FIG7, 3)
    assert not c[0, 8]                              # isolated F_{9,1} removed
    assert not c[2, 0] and not c[2, 1]              # 2-point cluster of C3 at P1-P2 removed
    assert c[3, 3:6].all()                          # a run of exactly h1 = 3 survives
    changed = np.argwhere(c != FIG7).tolist()
    assert changed == [[0, 8], [2, 0], [2, 1]]


def test_fig7b_c_d_selection():
    s = select_configurations(FIG7, h1=3, h2=0.4)
    np.testing.assert_allclose(s.fraction, [0.5, 0.7, 0.5, 0.3])
    assert s.filtered.tolist() == [0, 1, 2]         # C4 filtered out, p4 = 0.3 < 0.4
    assert s.dominated == {0: 1}                    # C1 dominated by C2
    assert s.dominant.tolist() == [1, 2]            # C2, C3 dominant
    assert s.n_m == 2 and s.covers == [(1, 2)] and s.complete
    assert s.graph_configs.tolist() == [1, 2]


def test_h2_boundary_is_kept():
    s = select_configurations(FIG7, h1=3, h2=0.3)
    assert 3 in s.filtered.tolist()                 # p4 == h2 is not "lower than"


@given(arrays(bool, st.tuples(st.integers(1, 6), st.integers(1, 25))), st.integers(1, 6))
def test_clean_matches_reference(f, h1):
    np.testing.assert_array_equal(clean_map(f, h1), clean_reference(f, h1))


@given(arrays(bool, st.tuples(st.integers(1, 9), st.integers(1, 70))))
def test_dominance_matches_definition4(f):
    f = np.vstack([f, f[:1]])                       # force one identical pair
    dom_by, cls, reps = dominance(f)
    p = f.sum(axis=1)
    for j in range(len(f)):
        strict = [k for k in range(len(f)) if k != j and not (f[j] & ~f[k]).any() and p[j] < p[k]]
        assert (dom_by[j] >= 0) == bool(strict)
        if dom_by[j] >= 0:
            k = dom_by[j]
            assert not (f[j] & ~f[k]).any() and p[j] < p[k]
        same = [k for k in range(len(f)) if (f[k] == f[j]).all()]
        assert [k for k in range(len(f)) if cls[k] == cls[j]] == same
        assert reps[cls[j]] == min(same)


def test_identical_maps_form_one_class():
    f = np.array([FIG7[1], FIG7[1], FIG7[2], FIG7[2], FIG7[1] & False], bool)
    f[4, :3] = True
    s = select_configurations(f, h1=2, h2=0.0)
    assert s.classes == [[0, 1], [2, 3]]
    assert s.dominant.tolist() == [0, 1, 2, 3]
    assert s.covers == [(0, 2)]
    assert s.graph_configs.tolist() == [0, 1, 2, 3]  # every class member goes to the graph
    assert s.dominated == {4: 0}


def brute_covers(c, target):
    for size in range(1, len(c) + 1):
        found = [comb for comb in combinations(range(len(c)), size)
                 if not (target & ~c[list(comb)].any(axis=0)).any()]
        if found:
            return size, found
    return 0, []


@pytest.mark.parametrize("seed", range(25))
def test_min_cover_and_enumeration_vs_brute_force(seed):
    rng = np.random.default_rng(seed)
    n, n_p = rng.integers(2, 10), rng.integers(5, 40)
    c = rng.random((n, n_p)) < rng.uniform(0.2, 0.6)
    target = c.any(axis=0)
    size, found = brute_covers(c, target)
    for method in ("ilp", "search", "auto"):
        n_m, chosen = minimum_cover_size(c, target, method=method)
        assert n_m == size and len(chosen) == size
        assert not (target & ~c[chosen].any(axis=0)).any()
    covers, trunc = enumerate_covers(c, n_m, target)
    assert covers == sorted(found) and not trunc


def test_enumeration_cap_reports_truncation():
    c = np.ones((6, 5), bool)
    covers, trunc = enumerate_covers(c, 1, max_covers=3)
    assert len(covers) == 3 and trunc


def test_uncovered_path_reports_ranges():
    f = np.zeros((2, 12), bool)
    f[0, 0:5] = True
    f[1, 7:10] = True
    s = select_configurations(f, h1=2, h2=0.0)
    assert not s.complete
    assert s.uncovered == [(5, 6), (10, 11)]
    assert s.n_m == 2 and s.covers == [(0, 1)]       # covers the most points
    assert point_ranges(np.array([1, 1, 0, 1], bool)) == [(0, 1), (3, 3)]


def test_fraction_eq13():
    np.testing.assert_allclose(feasible_fraction(FIG7), FIG7.mean(axis=1))


@pytest.mark.parametrize("h1", [0, -2, 1.5, "3", True])
def test_bad_h1(h1):
    with pytest.raises(ProblemError) as e:
        select_configurations(FIG7, h1=h1, h2=0.4)
    assert e.value.field == "h1"


@pytest.mark.parametrize("h2", [-0.01, 1.01, "x", None])
def test_bad_h2(h2):
    with pytest.raises(ProblemError) as e:
        select_configurations(FIG7, h1=3, h2=h2)
    assert e.value.field == "h2"


def test_bad_map_shape():
    with pytest.raises(ProblemError) as e:
        select_configurations(np.ones(5, bool), 3, 0.4)
    assert e.value.field == "fmap.feasible"


def test_bad_selection_input_names_the_field():
    with pytest.raises(ProblemError) as e:
        runs(np.ones(4, bool))
    assert e.value.field == "feasible"
    with pytest.raises(ProblemError) as e:
        minimum_cover_size(np.ones((2, 4), bool), method="greedy")
    assert e.value.field == "method"


@given(arrays(np.bool_, (7, 12), elements=st.booleans()))
def test_cover_counts_per_class_and_per_configuration_vs_brute_force(f):
    """Both counts of Step VII against brute force over every combination of n_m dominant
    configurations: per configuration (the paper's convention) and per class of identical
    maps; duplicated rows make classes of several members."""
    f = np.vstack([f, f[:2]])                      # two classes of two members
    sel = select_configurations(f, 1, 0.0)
    s = sel.summary()
    if not sel.complete or sel.n_m == 0:
        return
    cl = sel.feasible
    target = cl[sel.dominant].any(axis=0)
    brute = [c for c in combinations(sel.dominant.tolist(), sel.n_m)
             if (cl[list(c)].any(axis=0) == target).all()]
    assert s["n_covers"] == len(brute)
    assert s["n_cover_configs"] == len({j for c in brute for j in c})
    rows = {tuple(np.flatnonzero(cl[j])) for c in brute for j in c}
    assert s["n_cover_classes"] == len(rows)
    assert s["n_covers_per_class"] == len({frozenset(tuple(np.flatnonzero(cl[j])) for j in c)
                                           for c in brute})
