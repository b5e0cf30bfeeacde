"""The parametrized reconstruction of the case study (casestudy.tubular, bench/), its score against
the paper's facts (casestudy.score) and the calibration script (bench/calibrate_reconstruction.py).

* every member of the family (hypothesis over the parameter space) satisfies the paper's text:
  dimensions, on the ground, tube radius, point counts, the outer offset d_t, every path point
  clear of every tube by the platform's half-diagonal, the platform above the floor;
* PREVIOUS reproduces the reconstruction bundled before the calibration (the documented
  construction of tests/test_path.py) and the bundled files are the generator's output for
  CHOSEN;
* the score on a hand-made map whose counts are known; the script's --tiny mode runs.
"""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, assume, given, settings
from hypothesis import strategies as st

from casestudy import tubular as T
from casestudy.score import FACTS, GATE_WEIGHT, residual, score
from rcdpr.mapping.fmap import FeasibilityMap
from rcdpr.model import load_problem, parse_problem
from rcdpr.path import build_path, load_path_spec

ROOT = Path(__file__).resolve().parents[1]
CASES = ROOT / "src" / "rcdpr" / "cases"
_SPEC = importlib.util.spec_from_file_location(
    "calibrate_reconstruction", ROOT / "bench" / "calibrate_reconstruction.py")
CAL = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(CAL)


def _members():
    lo = {k: v[0] for k, v in T.DOMAIN.items()}
    hi = {k: v[1] for k, v in T.DOMAIN.items()}

    def fl(k):
        return st.floats(lo[k], hi[k], allow_nan=False)

    return st.builds(
        T.Reconstruction, end_height=fl("end_height"), centre_height=fl("centre_height"),
        centre_frame=st.booleans(), floor_tubes=st.booleans(), outer_end_frames=st.booleans(),
        outer_floor_chords=st.booleans(),
        outer_offset_mode=st.sampled_from(["planes", "axis"]),
        inner_offset_mode=st.sampled_from(["planes", "axis"]), outer_lift_deg=fl("outer_lift_deg"),
        outer_closed=st.booleans(), inner_offset=fl("inner_offset"),
        inner_end_inset=st.none() | fl("inner_end_inset"),
        position_error_max=fl("position_error_max"),
        orientation_error_max=fl("orientation_error_max"))


def _paths(rec):
    return {c: build_path(load_path_spec(T.path_spec(rec, c))) for c in ("outer", "inner")}


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow],
          phases=[Phase.explicit, Phase.reuse, Phase.generate])   # shrinking costs minutes
@given(_members())
def test_every_member_satisfies_the_text(rec):
    assume(not T.domain_violations(rec))
    paths = _paths(rec)
    assert T.check_text_constraints(rec, {c: p.positions for c, p in paths.items()}) == []
    nodes, _, _ = T.structure(rec)
    P = np.array(list(nodes.values()))
    # 5 m long along y, 2 m / 1.5 m wide (tube axes), on the ground, tube diameter 10 cm
    assert np.ptp(P[:, 1]) == pytest.approx(5.0)
    assert nodes["BR_m"][0] - nodes["BL_m"][0] == pytest.approx(2.0)
    assert nodes["BR_p"][0] - nodes["BL_p"][0] == pytest.approx(2.0)
    assert nodes["BR_0"][0] - nodes["BL_0"][0] == pytest.approx(1.5)
    assert P[:, 2].min() == pytest.approx(0.05)
    assert all(o["radius"] == 0.05 for o in T.environment_objects(rec))
    assert paths["outer"].n_points == 450 and paths["inner"].n_points == 500
    assert paths["inner"].closed
    # every path point clear of every tube by r_t + the platform's half-diagonal (independent
    # check: dense distance to the capsules written in the problem)
    problem = parse_problem(T.problem_data(rec, "outer"))
    p0, p1, r = problem.environment.capsules()
    for case, p in paths.items():
        X = p.positions
        ab = p1 - p0
        t = np.clip(np.einsum("nij,ij->ni", X[:, None, :] - p0[None], ab) / (ab * ab).sum(1), 0, 1)
        d = np.linalg.norm(X[:, None, :] - (p0[None] + t[..., None] * ab[None]), axis=2) - r
        assert d.min() >= T.PLATFORM_HALF_DIAGONAL - 1e-9, case
        assert X[:, 2].min() >= 0.125
    # outer: the top via points are d_t from the nearest tube axis (planes: from each face
    # plane, i.e. d_t sqrt(2) from the corner chord; axis: d_t from it)
    v = T.via_points(rec, "outer")
    dist = np.linalg.norm(v["TL_0"] - nodes["TL_0"])
    expect = 0.8 if rec.outer_offset_mode == "axis" else None
    if expect is not None:
        assert dist == pytest.approx(expect)
    else:
        assert dist >= 0.8


def test_round6_outer_route_is_the_fig15_reading():
    """§4.1.3: P_out passes 23 via-point visits, P1 = P5 = P11 = P23, and the CoM is d_t = 0.8 m
    from the axis of the tube it follows at every one of its 450 points."""
    rec = T.ROUND6
    path = build_path(load_path_spec(T.path_spec(rec, "outer")))
    assert len(path.route) == 23 and path.closed and path.n_points == 450
    assert len({path.route[i - 1] for i in (1, 5, 11, 23)}) == 1
    assert int(path.is_via.sum()) == 23
    # every leg is along one tube of the structure (the 17 followed ones, some twice)
    _, tubes, _ = T.structure(rec)
    pairs = {frozenset((a, b)) for _, a, b in tubes}
    assert all(frozenset(p) in pairs for p in zip(path.route[:-1], path.route[1:]))
    dev = T.offset_deviation(rec, path)
    assert np.isfinite(dev).all() and np.abs(dev).max() <= T.TUBES_OFFSET_TOL
    assert T.outer_text_violations(rec, path) == []


def test_offset_deviation_sees_the_axis_mode_drop():
    """Independent check of offset_deviation: with the ``axis`` offset the corner via points
    are d_t from the node along the bisector, so along the centre frame's top tube the CoM runs
    d_t / sqrt(2) above its axis (the 0.56 m of the previous reconstruction)."""
    rec = T.ROUND6.replace(outer_offset_mode="axis", outer_text_route=False, outer_route=0)
    path = build_path(load_path_spec(T.path_spec(rec, "outer")))
    dev = T.offset_deviation(rec, path)
    top = [k for k, s in enumerate(path.segments) if set(s) == {"TL_0", "TR_0"}]
    on_top = np.isin(path.segment, top)
    assert on_top.any()
    assert np.allclose(dev[on_top] + T.D_T, T.D_T / math.sqrt(2), atol=2e-3)
    assert any("offset" in b for b in T.outer_text_violations(rec.replace(outer_offset_mode="tubes",
        end_height=2.0), build_path(load_path_spec(T.path_spec(rec.replace(
            outer_offset_mode="tubes", end_height=2.0), "outer")))))


def test_text_route_violations_names_the_visits():
    assert T.text_route_violations(["A"] * 23) == []
    assert "18 via-point visits" in T.text_route_violations(["A"] * 18)[0]
    r = ["A"] * 23
    r[10] = "B"
    assert "P1, P5, P11, P23 are not one via point (A, A, B, A)" in T.text_route_violations(r)[0]


def test_out_of_domain_members_are_named():
    assert T.domain_violations(T.PREVIOUS) == []
    bad = T.PREVIOUS.replace(centre_frame=False, outer_end_frames=False)
    assert any("not connected" in b for b in T.domain_violations(bad))
    assert any("inner_offset" in b for b in T.domain_violations(T.PREVIOUS.replace(inner_offset=0.9)))


def test_previous_is_the_old_documented_construction():
    """PREVIOUS = the reconstruction bundled before issue 12 (square frames, pinv offsets,
    outer lift 30 deg, inner offset 0.4 m), as tests/test_path.py documented it."""
    from test_path import _offset_via_points
    for case, args in (("outer", (0.8, False, 1.0, 30.0)), ("inner", (0.4, True, -1.0, 0.0))):
        v = T.via_points(T.PREVIOUS, case)
        ref = _offset_via_points(*args, rec=T.PREVIOUS)
        assert set(v) == set(ref)
        for k in v:
            assert np.allclose(v[k], ref[k], atol=1e-12), (case, k)
    assert len(T.environment_objects(T.PREVIOUS)) == 20
    assert T.PREVIOUS.position_error_max == 0.001


def test_bundled_files_are_the_generators_output_for_chosen():
    for name, text in T.bundled_texts(T.CHOSEN).items():
        assert (CASES / name).read_text() == text, f"{name}: regenerate with " \
            "bench/calibrate_reconstruction.py --write"


@pytest.mark.parametrize("case", ["outer", "inner"])
def test_yaml_and_mapping_are_the_same_problem(case, tmp_path):
    rec = T.PREVIOUS.replace(end_height=1.5, outer_offset_mode="axis", centre_frame=False)
    for name, text in T.bundled_texts(rec).items():
        (tmp_path / name).write_text(text)
    a = load_problem(tmp_path / f"tubular-{case}.yaml")
    b = parse_problem(T.problem_data(rec, case))
    assert a.canonical() == b.canonical()


# ------------------------------------------------------------------------------ score
class _Configs:
    """Minimal configuration set over a (n, k) parameter array."""

    def __init__(self, names, par):
        self.parameter_names = tuple(names)
        self.par = np.asarray(par, float)

    def index_of(self, params):
        x = np.array([params[n] for n in self.parameter_names])
        hit = np.flatnonzero(np.all(np.abs(self.par - x) < 1e-9, axis=1))
        if not hit.size:
            raise KeyError(params)
        return int(hit[0])

    def parameters(self, index):
        return dict(zip(self.parameter_names, self.par[int(index)].tolist()))

    def exit_points(self, indices=None):
        ep = np.zeros((len(self.par), self.par.shape[1], 3))   # cable l moves with parameter l
        ep[:, :, 0] = self.par
        return ep if indices is None else ep[np.asarray(indices)]


def test_score_of_a_hand_made_inner_map():
    """5 configurations x 60 points: C0 and C1 cover everything (one class), C2 covers 40
    points (dominated), C3 has only runs shorter than h1 = 20 (cleaned away), C4 = Table 3's
    suspended optimum covers everything. Known: n_C' = 4 (C0, C1, C2, C4: p >= 0.25),
    n_d = 3 (C0, C1, C4), each covers alone."""
    n_p = 60
    f = np.zeros((5, n_p), bool)
    f[0] = f[1] = f[4] = True
    f[2, :40] = True
    f[3, ::3] = True
    tension = np.where(f, 100.0, np.nan)
    tension[4] = np.linspace(50.0, 150.0, n_p)
    fm = FeasibilityMap(feasible=f, capacity_margin=np.where(f, 10.0, -np.inf),
                        tension_norm=tension, position_error=np.where(f, 2e-4, np.nan),
                        failed=np.where(f, 0, 1).astype(np.uint8))
    par = [(0.25, 1.0, 0.5), (0.5, 1.0, 0.5), (1.0, 1.0, 0.5), (1.5, 1.0, 0.5), (0.75, 2.0, 1.25)]
    m = CAL.measure_inner(fm, _Configs(("w1", "w2", "w3"), par))
    assert m["inner.n_dominant"] == 3 and m["inner.n_alone"] == 3
    assert m["inner.alone_fraction"] == 1.0 and m["inner.paper_plan"] is True
    assert m["inner.table3.suspended_alone"] is True
    assert m["inner.table3.constrained_alone"] is False           # not in the set
    assert m["inner.table3.suspended.mu4"] == pytest.approx(100.0)
    assert m["inner.table3.suspended.mu5"] == pytest.approx(np.std(tension[4]))
    assert m["inner.table3.suspended.mu3"] == pytest.approx(200.0)   # um
    s = score(m)
    rows = {f.name: (ours, r) for f, ours, r in s.rows}
    assert rows["inner.n_dominant"][1] == pytest.approx(math.log(15 / 4))
    assert rows["inner.alone_fraction"][1] == 0.0 and rows["inner.paper_plan"][1] == 0.0
    assert rows["inner.table3.suspended.mu4"][1] == pytest.approx(abs(math.log(100 / 841.99)))
    assert rows["outer.n_m"][1] is None                            # not measured
    fit = sum(f.weight * r for f, _, r in s.rows if f.role == "fit" and r is not None)
    assert s.fit == pytest.approx(fit) and s.gates_passed
    assert s.n_missing == sum(1 for f in FACTS if f.name not in m)


def test_score_of_a_hand_made_outer_map():
    """Three configurations cover 90 points in thirds with overlaps; two copies of the middle
    one share its map. n_C' = 4, n_d = 4 (3 classes), n_m = 3: one triplet of classes, two
    triplets of configurations (the paper's count) from all four."""
    n_p = 90
    f = np.zeros((4, n_p), bool)
    f[0, :36] = True
    f[1, 30:66] = f[2, 30:66] = True
    f[3, 60:] = True
    fm = FeasibilityMap.from_feasible(f)
    par = [(1.1, 0.85, 1.85, 3.4), (-1.85, 2.4, 1.85, 3.4), (-2.1, 0.1, -1.1, 3.4),
           (1.1, 0.1, 1.85, 3.4)]
    cs = _Configs(("v1", "v2", "v3", "v4"), par)
    m = CAL.measure_outer(fm, cs, plans=False)
    assert m["outer.n_filtered"] == 4 and m["outer.n_dominant"] == 4
    assert m["outer.n_m"] == 3 and m["outer.n_covers"] == 2 and m["outer.n_cover_configs"] == 4
    assert m.pop("info.n_covers_per_class") == 1 and m.pop("info.n_cover_classes") == 3
    assert m["outer.table1_dominant"] == 4                         # C10*, C5*, C1*, C7*
    assert m["outer.shared_c1_c4"] and not m["outer.shared_c6_c10"]   # C7*, C10* differ
    assert m["outer.paper_plan"] is True and m["outer.mu1_plan.within_8"] is True
    s = score(m)
    rows = {f.name: r for f, _, r in s.rows}
    assert rows["outer.n_m"] == 0.0 and rows["outer.paper_plan"] == 0.0
    assert rows["outer.shared_c6_c10"] == 1.0


def test_residuals_and_bad_names():
    assert residual("count", 14, 14) == 0.0
    assert residual("count", 3, 7) == pytest.approx(math.log(2))
    assert residual("fraction", 1.0, 0.25) == 0.75
    assert residual("flag", True, False) == 1.0 and residual("gate", True, True) == 0.0
    assert residual("cost", 100.0, 100.0 * math.e) == pytest.approx(1.0)
    assert residual("cost", 100.0, float("nan")) > 1.0
    assert residual("count", 14, None) is None
    s = score({"inner.paper_plan": False})
    assert not s.gates_passed and s.fit == GATE_WEIGHT
    with pytest.raises(KeyError, match="unknown facts"):
        score({"inner.n_dominat": 3})


def test_calibration_tiny_mode_runs(capsys):
    assert CAL.main(["--tiny"]) == 0
    out = capsys.readouterr().out
    assert out.count("fit=") == 3
