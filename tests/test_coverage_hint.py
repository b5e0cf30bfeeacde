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
    first, *rest = field.splitlines()
    # a short first line: the points and the constraint (or the thresholds)
    assert first == ("no plan: path points (0-based) 10: no feasible configuration "
                     "(wrench_feasibility); 11: feasible only at isolated points; 8-9: removed "
                     "by h1 = 5, h2 = 0.25")
    assert len(first) < 160
    assert "  failing there: wrench_feasibility for 100 % of the configurations, "\
        "environment_collision for 100 % of the configurations" in rest
    assert any("Step VII(a)" in ln for ln in rest)
    assert "  would help: h1 = 3 (keeps a configuration at every one of these points; a plan "\
        "may still need a hand-over)" in rest
    assert rest[-1].startswith("  more: rcdpr map CASE --diagnose")
    assert "--h1 3" in cli and "h1 = " not in cli and "--" not in field.replace("--diagnose", "")\
        .replace("--queries", "").replace("--format", "")
    assert d.suggestion == (3, None)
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
        assert text.startswith("no plan: path points (0-based) 12-13: no feasible "
                               "configuration (wrench_feasibility)")
        assert e.value.diagnosis.unreachable == [(12, 13)]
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


def test_no_plan_of_a_cell_blocked_by_a_mesh_names_the_mesh(tmp_path, capsys):
    """A 12-cable user cell whose STL gantry crosses every upper cable: ``rcdpr plan`` says in
    its first line which points and which constraint, then names the gantry and its cables."""
    from cellutil import write_cell12
    from rcdpr.cli import main
    from rcdpr.planning.coverage import NoPlanError

    cell = write_cell12(tmp_path, blocked=True)
    assert main(["plan", str(cell), "--h1", "1", "--h2", "0.05", "--no-cache"]) == 2
    err = capsys.readouterr().err.splitlines()
    err = err[next(i for i, ln in enumerate(err) if ln.startswith("rcdpr plan: error:")):]
    assert err[0] == ("rcdpr plan: error: no plan: path points (0-based) 0-15: no feasible "
                      "configuration (environment_collision)")
    assert err[2].startswith("  responsible: 'gantry' (mesh 1), hit by cable(s) 0, 1, 2, 3 at "
                             "64 of the 64 poses there")
    assert err[-1].startswith(f"  more: rcdpr map {cell} --diagnose")
    # the same diagnosis as data (what the planner node sends as fields)
    from rcdpr import planning
    from rcdpr.mapping.engine import compute_map
    from rcdpr.model import load_problem
    from rcdpr.planning.settings import PlanSettings
    problem = load_problem(cell)
    fmap = compute_map(problem)
    with pytest.raises(NoPlanError) as e:
        planning.plan(fmap, problem.configurations(), PlanSettings(h1=1, h2=0.05))
    d = e.value.explained(problem, fmap).diagnosis
    assert [k.name for k in d.culprits][:1] == ["gantry"] and d.culprits[0].cables == [0, 1, 2, 3]
    assert d.culprit_cables[:4] == [0, 1, 2, 3] and d.unreachable == [(0, 15)]
