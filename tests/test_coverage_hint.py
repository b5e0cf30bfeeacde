"""The NO_PLAN hint (rcdpr.planning.coverage): the real cause of uncovered points, and
thresholds that do cover them, checked against Step VII itself (select_configurations) on
random maps; settings named in the terms of the interface (field vs ``rcdpr plan`` flag)."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays

from rcdpr.errors import PlanningError, render_settings, setting
from rcdpr.mapping.fmap import FeasibilityMap
from rcdpr.planning.coverage import _floor, diagnose_coverage
from rcdpr.planning.selection import point_ranges, select_configurations


def _covered(f, h1, h2):
    sel = select_configurations(f, h1, h2)
    return sel.feasible[sel.filtered].any(axis=0)


def _mask(ranges, n):
    m = np.zeros(n, bool)
    for a, b in ranges:
        m[a:b + 1] = True
    return m


def _random_map(seed):
    rng = np.random.default_rng(seed)
    f = rng.random((rng.integers(1, 7), rng.integers(2, 15))) < rng.uniform(0.2, 0.9)
    return f, int(rng.integers(1, 9)), float(rng.uniform(0.0, 1.0))


@settings(max_examples=300, deadline=None)
@given(f=arrays(bool, st.tuples(st.integers(1, 6), st.integers(2, 14))),
       h1=st.integers(1, 8), h2=st.floats(0.0, 1.0), seed=st.integers(0, 2**32 - 1),
       dense=st.booleans())
def test_causes_partition_the_uncovered_points_and_the_suggestion_covers_them(f, h1, h2, seed,
                                                                              dense):
    if dense:                          # hypothesis' arrays are sparse: random densities too
        f, h1, h2 = _random_map(seed)
    n_p = f.shape[1]
    covered = _covered(f, h1, h2)
    d = diagnose_coverage(f, covered, h1, h2)
    un, iso, thr = (_mask(r, n_p) for r in (d.unreachable, d.isolated, d.thresholds))
    assert not (un & iso).any() and not (un & thr).any() and not (iso & thr).any()
    assert ((un | iso | thr) == ~covered).all()
    assert not f[:, un].any()                                  # really no configuration there
    # isolated: not covered even with the weakest thresholds
    assert not (_covered(f, 1, 0.0) & iso).any()
    if not thr.any():
        assert d.h1_max is None and d.h2_max is None
        return
    # the suggested thresholds cover every threshold point (and keep what was covered)
    h1s, h2s = min(h1, d.h1_max), _floor(min(h2, d.h2_max))
    now = _covered(f, h1s, h2s)
    assert now[thr].all() and now[covered].all()
    # ... and they are the largest that do: one more point of h1, or the next fraction, loses one
    if d.h1_max + 1 <= h1:
        assert not _covered(f, d.h1_max + 1, 0.0)[thr].all()
    nxt = (round(d.h2_max * n_p) + 1) / n_p
    if nxt <= 1.0:
        assert not _covered(f, h1s, nxt)[thr].all()
    assert (d.h1_max < h1) or (d.h2_max < h2)                  # some setting must change


def test_message_names_the_cause_and_the_interface_terms():
    f = np.zeros((3, 12), bool)
    f[0, 0:8] = True                       # long run, p = 8/12
    f[1, 7:10] = True                      # run of 3 (h1 = 5 removes it)
    f[2, 11] = True                        # isolated single point
    failed = np.where(f, 0, 1).astype(np.uint8)      # wrench feasibility everywhere else
    failed[:, 10] |= 4                                # and a collision at point 10
    fm = FeasibilityMap(f, np.where(f, 1.0, -1.0), np.ones(f.shape), np.ones(f.shape), failed)
    covered = _covered(fm, 5, 0.25)
    d = diagnose_coverage(fm, covered, 5, 0.25)
    assert (d.unreachable, d.isolated, d.thresholds) == ([(10, 10)], [(11, 11)], [(8, 9)])
    assert (d.h1_max, d.h2_max) == (3, 0.25)
    assert d.failing == [("wrench_feasibility", 1.0), ("environment_collision", 1.0)]
    msg = d.message()
    field, cli = render_settings(msg), render_settings(msg, "cli")
    assert "no configuration of the layout is feasible at the points [(10, 10)]" in field
    assert "wrench_feasibility fails for 100 % of them" in field
    assert "isolated single points" in field and "[(11, 11)]" in field
    assert "(h1 = 5, h2 = 0.25) remove; h1 = 3 keep(s) them" in field
    assert "--h1 3" in cli and "h1 = " not in cli and "--" not in field
    # the suggestion works
    assert _covered(fm, 3, 0.25)[8:10].all()


def test_planners_raise_the_diagnosis_in_field_terms(monkeypatch):
    """Both planners say which points are unreachable; str() names fields, render('cli') flags."""
    from rcdpr import planning
    from rcdpr.planning.settings import PlanSettings

    f = np.zeros((2, 30), bool)
    f[0, :12] = True
    f[1, 14:] = True
    fm = FeasibilityMap(f, np.where(f, 1.0, -1.0), np.where(f, 100.0, np.nan),
                        np.where(f, 1e-4, np.nan), (~f).astype(np.uint8))

    class Configs:
        def exit_points(self, idx=None):
            ep = np.arange(2 * 3 * 3, dtype=float).reshape(2, 3, 3)
            return ep if idx is None else ep[np.asarray(idx)]

        def parameters(self, index):
            return {"v": float(index)}

    for planner in ("paper", "exact"):
        with pytest.raises(PlanningError) as e:
            planning.plan(fm, Configs(), PlanSettings(planner=planner, h1=2, h2=0.0))
        text = str(e.value)
        assert "no configuration of the layout is feasible at the points [(12, 13)]" in text
        assert "{setting:" not in text and "--h" not in e.value.render("field")
    assert point_ranges(~f.any(axis=0)) == [(12, 13)]


def test_setting_tokens_render_per_interface():
    text = f"try {setting('planner', 'exact')} or lower {setting('h1')}, {setting('budget_kind')}"
    assert render_settings(text) == "try planner = 'exact' or lower h1, budget_kind"
    assert render_settings(text, "cli") == "try --planner exact or lower --h1, --budget-kind"
    assert str(PlanningError(text)) == render_settings(text)
    assert PlanningError(text).render("cli") == render_settings(text, "cli")
    with pytest.raises(ValueError):
        render_settings(text, "ros")
