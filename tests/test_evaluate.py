"""Tests of rcdpr.constraints.evaluate.evaluate_poses and ``rcdpr evaluate`` (paper §3.5, Definition 1).

Each field is checked against an independent computation: the capacity-margin sign against one
LP per required-wrench vertex and the numpy hyperplane-shifting reference, tensions against eq. 3
and the bounds of eq. 5, distances against the numpy segment-distance reference, the
environment distance against per-cable calls, Definition 1 against the combination of the
individual constraints, and the pose error against a finite-difference-free re-solve of eq. 4
with the numpy stiffness reference.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from rcdpr.constraints import collision, statics, stiffness, wrench
from rcdpr.cli import main
from rcdpr.errors import ProblemError
from rcdpr.constraints.evaluate import CONSTRAINT_BITS, ConstraintSettings, evaluate_poses, failed_names
from rcdpr.model import load_problem


@pytest.fixture(scope="module")
def outer():
    return load_problem("tubular-outer")


@pytest.fixture(scope="module")
def sample(outer):
    path = outer.discretized_path()
    rng = np.random.default_rng(0)
    n = 300
    j = rng.integers(0, outer.configurations().n_configs, n)
    i = rng.integers(0, path.positions.shape[0], n)
    # add known good configurations (v1 = -2.1, v3 = 2.1, high v4) so that feasible poses occur
    j[:60] = rng.choice([359, 358, 239, 959, 479], 60)
    return j, path.positions[i], path.rotations[i], evaluate_poses(outer, j, path.positions[i], path.rotations[i])


def test_wrench_feasibility_matches_lp_and_reference(outer, sample):
    j, pos, rot, ev = sample
    exits = outer.configurations().exit_points(j)
    g = statics.cable_geometry(exits, pos, rot, outer.robot.anchors)
    W = statics.wrench_matrix(g.unit, g.r)
    r = outer.robot
    verts = outer.task.required_wrench_vertices()
    ref = wrench.capacity_margin_reference(W, r.tension_min, r.tension_max, verts, r.radius_of_gyration)
    fin = np.isfinite(ref)
    assert_allclose(ev.capacity_margin[fin], ref[fin], rtol=1e-9, atol=1e-7)
    lp = wrench.wrench_feasible_lp(W, r.tension_min, r.tension_max, verts)
    clear = np.abs(ev.capacity_margin) > 1e-6
    assert_array_equal(ev.wrench_feasible[clear], np.asarray(lp)[clear])
    assert_array_equal(ev.wrench_feasible, ev.capacity_margin > 0)
    assert ev.wrench_feasible.any() and not ev.wrench_feasible.all()


def test_tensions_balance_nominal_wrench_within_bounds(outer, sample):
    j, pos, rot, ev = sample
    exits = outer.configurations().exit_points(j)
    g = statics.cable_geometry(exits, pos, rot, outer.robot.anchors)
    W = statics.wrench_matrix(g.unit, g.r)
    has = np.all(np.isfinite(ev.tensions), axis=1)
    assert has.any()
    t = ev.tensions[has]
    assert_allclose(np.einsum("nij,nj->ni", W[has], t) + outer.task.weight_wrench(), 0.0, atol=1e-6)
    assert np.all(t >= outer.robot.tension_min - 1e-7) and np.all(t <= outer.robot.tension_max + 1e-7)
    assert_allclose(ev.tension_norm[has], np.linalg.norm(t, axis=1), rtol=1e-12)
    # wrench feasible => the nominal wrench (a point of the required box) has a distribution
    assert np.all(has[ev.wrench_feasible])
    # no distribution => NaN metrics and the pose-error constraint fails
    assert np.all(np.isnan(ev.tension_norm[~has])) and np.all(np.isnan(ev.position_error[~has]))
    assert not np.any(ev.pose_error_ok[~has])


def test_pose_error_matches_numpy_stiffness_reference(outer, sample):
    j, pos, rot, ev = sample
    has = np.all(np.isfinite(ev.tensions), axis=1)
    exits = outer.configurations().exit_points(j[has])
    g = statics.cable_geometry(exits, pos[has], rot[has], outer.robot.anchors)
    K = stiffness.stiffness_matrix(g, ev.tensions[has], outer.robot.cable_stiffness(g.length))
    pe = stiffness.pose_errors(K, outer.task.process_wrench_vertices())
    assert_allclose(ev.position_error[has], pe.position_error, rtol=1e-7)
    assert_allclose(ev.orientation_error[has], pe.orientation_error, rtol=1e-7)
    ok = (np.all(pe.max_abs_dt <= outer.task.position_error_max, axis=1)
          & np.all(pe.max_abs_dphi <= outer.task.orientation_error_max, axis=1))
    assert_array_equal(ev.pose_error_ok[has], ok)


def test_distances_and_definition_1(outer, sample):
    j, pos, rot, ev = sample
    exits = outer.configurations().exit_points(j)
    g = statics.cable_geometry(exits, pos, rot, outer.robot.anchors)
    B = pos[:, None, :] + g.r
    dcc = collision.cable_cable_min_distance(exits, B, backend="numpy")
    assert_allclose(ev.cable_cable_min_distance, dcc, rtol=1e-10, atol=1e-12)
    phi = outer.robot.cable_diameter
    assert_array_equal(ev.cable_interference, ev.cable_cable_min_distance < phi)
    denv = np.min([collision.environment_min_distance(exits[:, c], B[:, c], outer.environment)
                   for c in range(exits.shape[1])], axis=0)
    assert_allclose(ev.environment_min_distance, denv, rtol=1e-12)
    assert_array_equal(ev.environment_collision, ev.environment_min_distance < phi / 2)
    expect = ev.wrench_feasible & ~ev.cable_interference & ~ev.environment_collision & ev.pose_error_ok
    assert_array_equal(ev.feasible, expect)
    bits = (np.where(~ev.wrench_feasible, 1, 0) | np.where(ev.cable_interference, 2, 0)
            | np.where(ev.environment_collision, 4, 0) | np.where(~ev.pose_error_ok, 8, 0))
    assert_array_equal(ev.failed, bits)
    assert ev.feasible.any() and ev.cable_interference.any() and ev.environment_collision.any()


def test_settings_disable_constraints(outer, sample):
    j, pos, rot, ev = sample
    s = ConstraintSettings(constraints=("wrench_feasibility",))
    ev2 = evaluate_poses(outer, j, pos, rot, settings=s)
    assert_array_equal(ev2.feasible, ev.wrench_feasible)
    assert_array_equal(ev2.failed, ev.failed & CONSTRAINT_BITS["wrench_feasibility"])
    assert_array_equal(ev2.capacity_margin, ev.capacity_margin)


def test_default_rotation_is_task_rotation(outer):
    pos = np.array([[0.0, 0.0, 1.5], [0.5, -1.0, 2.0]])
    a = evaluate_poses(outer, [359, 12], pos)
    b = evaluate_poses(outer, [359, 12], pos, np.tile(outer.task.rotation, (2, 1, 1)))
    assert_array_equal(a.capacity_margin, b.capacity_margin)
    assert len(a) == 2 and a.row(0)["feasible"] == bool(a.feasible[0])


@pytest.mark.parametrize("args, field", [
    (([14400], [[0, 0, 1]]), r"config_indices\[0\]"),
    (([-1], [[0, 0, 1]]), r"config_indices\[0\]"),
    (([[1]], [[0, 0, 1]]), "config_indices"),
    (([1.5], [[0, 0, 1]]), "config_indices"),
    (([1, 2], [[0, 0, 1]]), "positions"),
    (([1], [[0, 0]]), "positions"),
    (([1], [[0, np.nan, 1]]), r"positions\[0\]"),
    (([1], [[0, 0, 1]], np.zeros((1, 3, 3))), r"rotations\[0\]"),
    (([1], [[0, 0, 1]], np.eye(3)), "rotations"),
    (([1], [[0, 0, 1]], [[[np.inf, 0, 0], [0, 1, 0], [0, 0, 1]]]), r"rotations\[0\]"),
])
def test_bad_input_raises_problem_error(outer, args, field):
    with pytest.raises(ProblemError, match=field):
        evaluate_poses(outer, *args)


# ----------------------------------------------------------------------------- CLI
def run_cli(capsys, tmp_path, queries, case="tubular-outer", raw=None):
    f = tmp_path / "q.json"
    f.write_text(raw if raw is not None else json.dumps(queries))
    code = main(["evaluate", case, "--queries", str(f)])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_prints_one_object_per_query(capsys, tmp_path, outer):
    path = outer.discretized_path()
    qs = [{"config": 359, "position": path.positions[100].tolist()},
          {"config": {"v1": -2.1, "v2": 0.6, "v3": 2.1, "v4": 3.4}, "position": path.positions[100].tolist()},
          {"config": 0, "position": [0.0, 0.0, 0.3]}]
    code, out, err = run_cli(capsys, tmp_path, qs)
    assert code == 0, err
    res = json.loads(out)
    assert len(res) == 3 and res[0]["config"] == res[1]["config"] == 359
    ev = evaluate_poses(outer, [359, 0], np.array([path.positions[100], [0.0, 0.0, 0.3]]))
    for r, k in ((res[0], 0), (res[2], 1)):
        assert r["feasible"] == bool(ev.feasible[k])
        assert r["wrench_feasible"] == bool(ev.wrench_feasible[k])
        assert r["failed"] == failed_names(int(ev.failed[k]))
        for key in ("capacity_margin", "tension_norm", "position_error", "orientation_error",
                    "cable_cable_min_distance"):
            v = getattr(ev, key)[k]
            if np.isfinite(v):
                assert r[key] == pytest.approx(float(v), rel=1e-12)
            else:                    # the documented strings "-inf" / "inf" / "nan"
                assert r[key] == str(float(v)) and np.isnan(float(r[key])) == np.isnan(v) \
                    and (np.isnan(v) or float(r[key]) == v)
        assert (r["tensions"] is None) == (not np.all(np.isfinite(ev.tensions[k])))
        for key in ("cable_interference", "environment_collision", "pose_error_ok"):
            assert r[key] == bool(getattr(ev, key)[k])
    assert res[0] == res[1]


@pytest.mark.parametrize("queries, raw, case, needle", [
    ([], None, "no-such-case", "case"),
    ([{"config": 14400, "position": [0, 0, 1]}], None, "tubular-outer", "queries[0].config"),
    ([{"config": 1, "position": [0, 0, 1]}, {"config": 1, "position": [0, 1]}], None, "tubular-outer",
     "queries[1].position"),
    (None, '[{"config": 1, "position": [0, NaN, 1]}]', "tubular-outer", "queries[0].position"),
    ([{"config": {"v9": 1.0}, "position": [0, 0, 1]}], None, "tubular-outer", "queries[0].config.v9"),
    ([{"config": {"v1": 0.3, "v2": 0.6, "v3": 2.1, "v4": 3.4}, "position": [0, 0, 1]}], None,
     "tubular-outer", "queries[0].config.v1"),
    (None, '[{"config": 1, "position": [0, 0, 1]', "tubular-outer", "malformed JSON"),
    ({"config": 1}, None, "tubular-outer", "queries"),
    ([], None, "tubular-outer", "queries"),
    ([{"config": 1}], None, "tubular-outer", "queries[0].position"),
    ([{"config": True, "position": [0, 0, 1]}], None, "tubular-outer", "queries[0].config"),
    ([{"config": 1, "position": [0, 0, 1], "colour": 3}], None, "tubular-outer", "queries[0].colour"),
    ([{"config": 1, "position": [0, 0, 1], "rotation": [[2, 0, 0], [0, 1, 0], [0, 0, 1]]}], None,
     "tubular-outer", "queries[0].rotation"),
    ([5], None, "tubular-outer", "queries[0]"),
])
def test_cli_bad_input_exits_2_with_one_line(capsys, tmp_path, queries, raw, case, needle):
    code, out, err = run_cli(capsys, tmp_path, queries, case=case, raw=raw)
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rcdpr evaluate: error:")
    assert needle in lines[0]


def test_cli_missing_file_exits_2(capsys, tmp_path):
    code = main(["evaluate", "tubular-outer", "--queries", str(tmp_path / "none.json")])
    err = capsys.readouterr().err
    assert code == 2 and "queries" in err and len(err.strip().splitlines()) == 1
