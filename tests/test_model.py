"""Tests of rcdpr.model (problem description, paper §3.1-3.5, §4.1) and rcdpr.model.expr."""

from __future__ import annotations

import copy
import itertools
import json
import math
import pathlib
import re

import numpy as np
import pytest
import trimesh
import yaml
from hypothesis import given, strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from rcdpr import model
from rcdpr.errors import PathError, ProblemError, UnknownCaseError
from rcdpr.model.expr import Expression, ExpressionError
from rcdpr.model import load_problem, parse_problem
from rcdpr.path import PathSpec

ROOT = pathlib.Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "problem-format.md"

# ---------------------------------------------------------------------------------------------
# the paper's numbers, typed out independently of the case files
# ---------------------------------------------------------------------------------------------
LS = 7.0
V13 = [-2.10, -1.85, -1.60, -1.35, -1.10, 1.10, 1.35, 1.60, 1.85, 2.10]          # eqs. 37, 39
V24 = [0.10, 0.35, 0.60, 0.85, 1.10, 1.90, 2.15, 2.40, 2.65, 2.90, 3.15, 3.40]   # eqs. 38, 40
W1 = [0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0, 2.25]                       # eq. 45
W23 = [0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0, 2.25]                         # eqs. 46, 47


def outer_exit_points(v1, v2, v3, v4):
    """Eqs. 33-36."""
    h = LS / 2
    return np.array([[v1, -h, v4], [v1, -h, v2], [v1, h, v4], [v1, h, v2],
                     [v3, h, v4], [v3, h, v2], [v3, -h, v4], [v3, -h, v2]])


def inner_exit_points(w1, w2, w3):
    """Eqs. 41-44."""
    h = LS / 2
    return np.array([[-w1, -h, w2], [-w1, -h, w3], [-w1, h, w2], [-w1, h, w3],
                     [w1, h, w2], [w1, h, w3], [w1, -h, w2], [w1, -h, w3]])


def paper_anchors(wp=0.20, lp=0.20, hp=0.25, c0=0.035):
    """Eqs. 25-32."""
    return np.array([
        [-wp / 2 - c0, -lp / 2, -hp / 2], [-wp / 2, -lp / 2 - c0, hp / 2],
        [-wp / 2 - c0, lp / 2, -hp / 2], [-wp / 2, lp / 2 + c0, hp / 2],
        [wp / 2 + c0, lp / 2, -hp / 2], [wp / 2, lp / 2 + c0, hp / 2],
        [wp / 2 + c0, -lp / 2, -hp / 2], [wp / 2, -lp / 2 - c0, hp / 2]])


@pytest.fixture(scope="module")
def outer():
    return load_problem("tubular-outer")


@pytest.fixture(scope="module")
def inner():
    return load_problem("tubular-inner")


# ---------------------------------------------------------------------------------------------
# a small user problem (dict) to mutate in the error tests
# ---------------------------------------------------------------------------------------------

def small_problem() -> dict:
    return {
        "name": "small",
        "robot": {
            "anchors": [[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0],
                        [-0.1, 0.0, 0.1], [0.1, 0.0, 0.1]],
            "cable_diameter": 0.002,
            "stiffness": 1.0e5,
            "tension_max": 1000.0,
        },
        "layout": {
            "constants": {"L": 3.0, "W": 2.0, "H": 2.5},
            "parameters": {"h": {"values": [1.5, 2.0, 2.5]}, "d": [0.0, 0.5]},
            "exit_points": [["-L/2", "-W/2", "h"], ["L/2", "-W/2", "h"], ["L/2", "W/2", "h"],
                            ["-L/2", "W/2", "h"], ["-L/2 + d", 0, 0.0], ["L/2 - d", 0, 0]],
            "base": {"min": ["-L/2", "-W/2", 0], "max": ["L/2", "W/2", "H"]},
        },
        "task": {"mass": 5.0, "position_error_max": 0.002, "orientation_error_max": 0.02},
        "environment": {"objects": [
            {"type": "box", "size": [0.5, 0.4, 0.3], "pose": {"position": [0.0, 0.0, 0.15]}}]},
    }


def error_of(data, **kw) -> ProblemError:
    with pytest.raises(ProblemError) as info:
        parse_problem(data, **kw)
    return info.value


def test_small_problem_loads():
    p = parse_problem(small_problem())
    assert p.robot.n_cables == 6
    assert p.configurations().n_configs == 6
    assert p.configurations().parameter_names == ("h", "d")
    assert_allclose(p.task.gravity, [0, 0, -9.80665])
    assert_allclose(p.task.position_error_max, [0.002] * 3)
    assert p.path is None and p.source is None


# ---------------------------------------------------------------------------------------------
# the bundled case study (§4.1)
# ---------------------------------------------------------------------------------------------

def test_bundled_cases_listed():
    assert {"tubular-outer", "tubular-inner"} <= set(model.bundled_cases())
    assert not any(n.endswith(".path") for n in model.bundled_cases())


def test_config_counts(outer, inner):
    assert outer.configurations().n_configs == 14400
    assert inner.configurations().n_configs == 810
    assert outer.configurations().shape == (10, 12, 10, 12)
    assert inner.configurations().shape == (10, 9, 9)
    assert len(outer.configurations()) == 14400


@pytest.mark.parametrize("case, sets", [("outer", (V13, V24, V13, V24)), ("inner", (W1, W23, W23))])
def test_index_order_is_itertools_product(case, sets, outer, inner):
    cs = {"outer": outer, "inner": inner}[case].configurations()
    expected = np.array(list(itertools.product(*sets)))
    assert_array_equal(cs.parameter_array(), expected)
    rng = np.random.default_rng(0)
    idx = rng.integers(0, cs.n_configs, 50)
    assert_array_equal(cs.parameter_array(idx), expected[idx])
    for j in idx[:10]:
        assert list(cs.parameters(int(j)).values()) == list(expected[j])
        assert cs.index_of(cs.parameters(int(j))) == j


def test_outer_exit_points_match_eqs_33_36(outer):
    cs = outer.configurations()
    all_points = cs.exit_points()
    assert all_points.shape == (14400, 8, 3)
    rng = np.random.default_rng(1)
    for j in rng.integers(0, 14400, 25):
        i1, i2, i3, i4 = np.unravel_index(j, (10, 12, 10, 12))
        ref = outer_exit_points(V13[i1], V24[i2], V13[i3], V24[i4])
        assert_allclose(all_points[j], ref, atol=1e-12)
        assert_allclose(cs.exit_points(int(j)), ref, atol=1e-12)
    assert cs.parameter_names == ("v1", "v2", "v3", "v4")


def test_inner_exit_points_match_eqs_41_44(inner):
    cs = inner.configurations()
    rng = np.random.default_rng(2)
    idx = rng.integers(0, 810, 20)
    pts = cs.exit_points(idx)
    for row, j in enumerate(idx):
        i1, i2, i3 = np.unravel_index(j, (10, 9, 9))
        assert_allclose(pts[row], inner_exit_points(W1[i1], W23[i2], W23[i3]), atol=1e-12)
    assert cs.parameter_names == ("w1", "w2", "w3")


def test_exit_points_subset_without_cache_matches_full():
    p = load_problem("tubular-outer")  # fresh, nothing cached yet
    cs = p.configurations()
    cs._all = None
    idx = np.array([[0, 14399], [7, 1234]])
    sub = cs.exit_points(idx)
    assert sub.shape == (2, 2, 8, 3)
    assert_allclose(sub, cs.exit_points()[idx])


def test_outer_coincident_exit_points_when_v2_equals_v4(outer):
    cs = outer.configurations()
    params = cs.parameter_array()
    pts = cs.exit_points()
    same = np.isclose(params[:, 1], params[:, 3])
    assert same.sum() == 10 * 10 * 12
    for a, b in [(0, 1), (2, 3), (4, 5), (6, 7)]:
        coincide = np.all(pts[:, a] == pts[:, b], axis=-1)
        assert_array_equal(coincide, same)


def test_distinct_exit_points(outer, inner):
    for p, counts in [(outer, [120] * 8), (inner, [90] * 8)]:
        cs = p.configurations()
        points, inverse = cs.distinct_exit_points()
        assert inverse.shape == (cs.n_configs, 8)
        assert [len(u) for u in points] == counts
        pts = cs.exit_points()
        for c in range(8):
            assert_array_equal(points[c][inverse[:, c]], pts[:, c])
            assert len(np.unique(points[c], axis=0)) == len(points[c])


def test_robot_numbers_of_section_4_1_1(outer):
    r = outer.robot
    assert r.n_cables == 8
    assert_allclose(r.anchors, paper_anchors(), atol=1e-15)
    assert r.cable_diameter == 0.004 and r.young_modulus == 100e9
    assert r.stiffness_model == "constant"
    assert_allclose(r.stiffness, 252e3)
    assert_allclose(r.tension_min, 0.0)
    assert r.tension_max1 == pytest.approx(6990.0)              # 34.95 kN / 5
    assert r.tension_max2 == pytest.approx(2 * 10 * 45 / 0.15)  # = 6000 N
    assert_allclose(r.tension_max, 6000.0)
    b = paper_anchors()
    rg = math.sqrt(sum(float(x) ** 2 for row in b for x in row) / 8)  # eqs. 20-21
    assert r.radius_of_gyration == pytest.approx(rg)


def test_task_numbers_of_section_4_1_3(outer, inner):
    for p in (outer, inner):
        t = p.task
        assert t.mass == 31.0
        assert_allclose(t.weight_wrench(), [0, 0, -310.0, 0, 0, 0])  # eq. 49
        v = t.required_wrench_vertices()
        assert v.shape == (4, 6)
        expected = {(fx, fy, -310.0, 0, 0, 0) for fx in (-30.0, 30.0) for fy in (-30.0, 30.0)}
        assert {tuple(map(float, row)) for row in v} == expected
        assert_allclose(t.process_wrench_vertices(), v - t.weight_wrench())
        assert_allclose(t.rotation, np.eye(3))
        # pose-error thresholds: not in the paper, calibrated (casestudy.tubular.CHOSEN)
        from casestudy.tubular import CHOSEN
        assert_allclose(t.position_error_max, CHOSEN.position_error_max)
        assert_allclose(t.orientation_error_max, CHOSEN.orientation_error_max)


def test_environment_is_the_reconstructed_structure(outer):
    from casestudy.tubular import CHOSEN
    env = outer.environment
    p0, p1, r = env.capsules()
    n_tubes = 8 + (3 if CHOSEN.centre_frame else 2) * (3 + CHOSEN.floor_tubes)
    assert p0.shape == (n_tubes, 3) and len(env.objects) == n_tubes
    assert_allclose(r, 0.05)
    axes = np.concatenate([p0, p1])
    assert_allclose(axes.min(axis=0), [-1.0, -2.5, 0.05])
    assert_allclose(axes.max(axis=0), [1.0, 2.5, 0.05 + max(CHOSEN.end_height,
                                                            CHOSEN.centre_height)])
    assert (axes[:, 2] - 0.05).min() == pytest.approx(0.0)  # lies on the ground
    mid = np.isclose(axes[:, 1], 0.0)
    assert_allclose(np.abs(axes[mid, 0]).max(), 0.75)       # 1.5 m wide at its centre
    assert_allclose(axes[mid, 2].max(), 0.05 + CHOSEN.centre_height)
    ends = np.isclose(np.abs(axes[:, 1]), 2.5)
    assert_allclose(np.abs(axes[ends, 0]).max(), 1.0)       # 2 m wide at its extremities
    lengths = np.linalg.norm(p1 - p0, axis=1)
    assert np.all(lengths > 1.0)
    for getter in (env.spheres, env.cylinders, env.boxes):
        assert getter()[0].shape[0] == 0
    assert env.meshes() == []


def test_exit_points_inside_the_base(outer, inner):
    for p in (outer, inner):
        lo, hi = p.layout.base_bounds
        assert_allclose(lo, [-2.25, -3.5, 0.0])
        assert_allclose(hi, [2.25, 3.5, 4.0])
        pts = p.configurations().exit_points()
        assert np.all(pts >= lo - 1e-12) and np.all(pts <= hi + 1e-12)


def test_bundled_path_reference(outer, inner):
    for p, name in [(outer, "tubular-outer.path.yaml"), (inner, "tubular-inner.path.yaml")]:
        assert p.source.name == f"{p.name}.yaml"
        file = p.source.parent / name
        assert file.is_file()
        assert isinstance(p.path, PathSpec)
        assert p.path_file == file.resolve()


# ---------------------------------------------------------------------------------------------
# ConfigurationSet API
# ---------------------------------------------------------------------------------------------

def test_index_of_errors_and_tolerance(outer):
    cs = outer.configurations()
    good = {"v1": -2.10, "v2": 0.10, "v3": 2.10, "v4": 3.40}
    assert cs.index_of(good) == int(np.ravel_multi_index((0, 0, 9, 11), cs.shape))
    assert cs.index_of({**good, "v2": 0.10 + 5e-10}) == cs.index_of(good)
    with pytest.raises(ProblemError, match="not in its value set") as e:
        cs.index_of({**good, "v2": 0.10 + 1e-6})
    assert e.value.field == "parameters.v2"
    with pytest.raises(ProblemError, match="unknown design parameter") as e:
        cs.index_of({**good, "v5": 1.0})
    assert e.value.field == "parameters.v5"
    with pytest.raises(ProblemError, match="missing") as e:
        cs.index_of({"v1": -2.10, "v2": 0.10, "v3": 2.10})
    assert e.value.field == "parameters.v4"
    with pytest.raises(ProblemError, match="finite"):
        cs.index_of({**good, "v1": float("nan")})


def test_index_range_errors(outer):
    cs = outer.configurations()
    with pytest.raises(ProblemError, match="out of range"):
        cs.exit_points([0, 14400])
    with pytest.raises(ProblemError, match="out of range"):
        cs.parameters(-1)
    with pytest.raises(ProblemError, match="integers"):
        cs.parameter_array([0.5])
    assert cs.exit_points(3).shape == (8, 3)
    assert cs.parameter_array(3).shape == (4,)


# ---------------------------------------------------------------------------------------------
# robot, task, environment details
# ---------------------------------------------------------------------------------------------

def test_cable_stiffness_models():
    p = parse_problem(small_problem())
    lengths = np.random.default_rng(3).uniform(0.5, 3.0, (4, 5, 6))
    assert_allclose(p.robot.cable_stiffness(lengths), np.full((4, 5, 6), 1e5))
    d = small_problem()
    d["robot"].update(stiffness_model="EA_over_length", young_modulus=2e11)
    del d["robot"]["stiffness"]
    r = parse_problem(d).robot
    assert r.stiffness is None
    expected = 2e11 * (math.pi * 0.002 ** 2 / 4) / lengths
    assert_allclose(r.cable_stiffness(lengths), expected, rtol=1e-14)
    with pytest.raises(ProblemError, match="^lengths: .*shape"):
        r.cable_stiffness(np.ones(5))
    with pytest.raises(ProblemError, match="^lengths: .*positive"):
        r.cable_stiffness(np.zeros(6))


def test_per_cable_stiffness_and_tension_limits():
    d = small_problem()
    d["robot"]["stiffness"] = [1e5, 2e5, 3e5, 4e5, 5e5, 6e5]
    d["robot"]["tension_min"] = 10.0
    del d["robot"]["tension_max"]
    d["robot"]["motor"] = {"torque": 2.0, "gearbox_ratio": 5.0, "winch_diameter": 0.05}
    r = parse_problem(d).robot
    assert_allclose(r.stiffness, [1e5, 2e5, 3e5, 4e5, 5e5, 6e5])
    assert_allclose(r.tension_max, 2 * 5.0 * 2.0 / 0.05)  # = 400 N, no structural limit
    assert_allclose(r.tension_min, 10.0)
    d["robot"]["structural_tension_max"] = 600.0
    d["robot"]["tension_safety_factor"] = 2.0
    assert_allclose(parse_problem(d).robot.tension_max, 300.0)  # min(600/2, 400)


def test_orientation_rpy_and_quaternion():
    d = small_problem()
    rpy = [0.1, -0.2, 0.3]
    d["task"]["orientation"] = {"rpy": rpy}
    R = parse_problem(d).task.rotation
    c, s = np.cos, np.sin
    Rx = np.array([[1, 0, 0], [0, c(rpy[0]), -s(rpy[0])], [0, s(rpy[0]), c(rpy[0])]])
    Ry = np.array([[c(rpy[1]), 0, s(rpy[1])], [0, 1, 0], [-s(rpy[1]), 0, c(rpy[1])]])
    Rz = np.array([[c(rpy[2]), -s(rpy[2]), 0], [s(rpy[2]), c(rpy[2]), 0], [0, 0, 1]])
    assert_allclose(R, Rz @ Ry @ Rx, atol=1e-14)
    # quaternion [x, y, z, w] of a 90 deg yaw, given unnormalized
    d["task"]["orientation"] = {"quaternion": [0, 0, 2 * math.sin(math.pi / 4), 2 * math.cos(math.pi / 4)]}
    assert_allclose(parse_problem(d).task.rotation, [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-14)
    d["task"]["orientation"] = {"quaternion": [0, 0, 0, 0]}
    assert error_of(d).field == "task.orientation.quaternion"
    d["task"]["orientation"] = {"rpy": [0, 0, 0], "quaternion": [0, 0, 0, 1]}
    assert error_of(d).field == "task.orientation.quaternion"


def test_process_wrench_vertices_brute_force():
    d = small_problem()
    lo = [-1.0, -2.0, 0.0, -0.5, 0.0, 0.0]
    hi = [1.0, 2.0, 3.0, -0.5, 0.0, 0.25]
    d["task"].update(process_wrench_min=lo, process_wrench_max=hi, gravity=[0, 0, -10])
    t = parse_problem(d).task
    brute = {tuple(v) for v in itertools.product(*zip(lo, hi))}  # 64 corners, duplicates merged
    got = t.process_wrench_vertices()
    assert len(got) == len(brute) == 16
    assert {tuple(map(float, v)) for v in got} == brute
    w = np.array([0, 0, -50.0, 0, 0, 0])
    assert {tuple(map(float, v)) for v in t.required_wrench_vertices()} == \
        {tuple(np.add(v, w)) for v in brute}
    d["task"]["process_wrench_max"] = [1.0, 2.0, 3.0, -0.6, 0.0, 0.25]
    e = error_of(d)
    assert e.field == "task.process_wrench_max[3]"


def test_environment_shapes_and_poses(tmp_path):
    mesh_file = tmp_path / "ico.stl"
    trimesh.creation.icosphere(subdivisions=1, radius=0.2).export(mesh_file)
    d = small_problem()
    yaw90 = {"rpy": [0, 0, math.pi / 2]}
    d["environment"]["objects"] = [
        {"type": "sphere", "radius": 0.1, "center": [1, 0, 0], "pose": {"position": [0, 0, 1], **yaw90}},
        {"type": "capsule", "p0": [0, 0, 0], "p1": [1, 0, 0], "radius": 0.05,
         "pose": {"position": [0.5, 0, 0], **yaw90}},
        {"type": "cylinder", "p0": [0, 0, 0], "p1": [0, 0, 1], "radius": 0.2},
        {"type": "box", "size": [1, 2, 3], "pose": {"position": [0, 0, 1.5], **yaw90}},
        {"type": "mesh", "file": "ico.stl", "scale": 2.0, "pose": {"position": [0, 0, 1]}},
    ]
    env = parse_problem(d, base_dir=tmp_path).environment
    c, r = env.spheres()
    assert_allclose(c, [[0, 1, 1]], atol=1e-15)
    p0, p1, r = env.capsules()
    assert_allclose(p0, [[0.5, 0, 0]], atol=1e-15)
    assert_allclose(p1, [[0.5, 1, 0]], atol=1e-15)
    assert env.cylinders()[0].shape == (1, 3)
    bc, bR, bh = env.boxes()
    assert_allclose(bh, [[0.5, 1, 1.5]])
    assert_allclose(bR[0] @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    (m,) = env.meshes()
    assert_allclose(m.bounds, [[-0.4, -0.4, 0.6], [0.4, 0.4, 1.4]], atol=1e-6)


# ---------------------------------------------------------------------------------------------
# canonical form
# ---------------------------------------------------------------------------------------------

def test_canonical_is_stable_and_sensitive(tmp_path, outer):
    a = outer.canonical()
    assert json.loads(json.dumps(a)) == a
    assert load_problem("tubular-outer").canonical() == a
    assert set(a) >= {"robot", "layout", "task", "environment", "path"}
    assert "tubular-outer" not in json.dumps(a)  # name is not content
    d = small_problem()
    base = parse_problem(d).canonical()
    d2 = copy.deepcopy(d)
    d2["name"] = "other"
    d2["layout"]["exit_points"][0] = ["-L / 2", "-W/2", "h"]  # whitespace only
    assert parse_problem(d2).canonical() == base
    for mutate in (lambda x: x["layout"]["parameters"]["d"].append(0.7),
                   lambda x: x["task"].update(mass=5.5),
                   lambda x: x["robot"].update(tension_max=999.0),
                   lambda x: x["environment"]["objects"][0].update(size=[0.5, 0.4, 0.31])):
        d3 = copy.deepcopy(d)
        mutate(d3)
        assert parse_problem(d3).canonical() != base


def test_canonical_hashes_mesh_content(tmp_path):
    d = small_problem()
    d["environment"]["objects"].append({"type": "mesh", "file": "m.stl"})
    trimesh.creation.box(extents=[0.2, 0.2, 0.2]).export(tmp_path / "m.stl")
    one = parse_problem(d, base_dir=tmp_path).canonical()
    other = tmp_path / "moved"
    other.mkdir()
    (other / "m.stl").write_bytes((tmp_path / "m.stl").read_bytes())
    assert parse_problem(d, base_dir=other).canonical() == one
    trimesh.creation.box(extents=[0.2, 0.2, 0.3]).export(tmp_path / "m.stl")
    assert parse_problem(d, base_dir=tmp_path).canonical() != one


# ---------------------------------------------------------------------------------------------
# path section
# ---------------------------------------------------------------------------------------------

PATH = {"via_points": {"A": [0.0, 0.0, 1.0], "B": [0.5, 0.0, 1.0]}, "segments": [["A", "B"]],
        "n_points": 5}


def test_path_inline_and_file(tmp_path):

    d = small_problem()
    d["path"] = PATH
    assert isinstance(parse_problem(d).path, PathSpec)
    (tmp_path / "p.path.yaml").write_text(yaml.safe_dump(PATH))
    (tmp_path / "prob.yaml").write_text(yaml.safe_dump({**small_problem(), "path": "p.path.yaml"}))
    p = load_problem(tmp_path / "prob.yaml")
    assert isinstance(p.path, PathSpec)
    assert p.path_file == (tmp_path / "p.path.yaml").resolve()
    assert p.canonical()["path"] == parse_problem(d).canonical()["path"]


def test_path_errors_are_prefixed(tmp_path):
    d = small_problem()
    d["path"] = {**PATH, "bogus": 1}
    assert error_of(d).field == "path.bogus"
    d["path"] = {**PATH, "segments": [["A", "C"]]}
    e = error_of(d)
    assert e.field.startswith("path.segments")
    assert isinstance(e, PathError)
    (tmp_path / "bad.path.yaml").write_text("via_points: {A: [0, 0, 1]\n")
    d["path"] = "bad.path.yaml"
    e = error_of(d, base_dir=tmp_path)
    assert "YAML syntax error" in str(e)
    d["path"] = 3
    assert error_of(d).field == "path"


def test_missing_path_file_is_an_error_naming_the_field(tmp_path):
    d = small_problem()
    d["path"] = "nothing-here.path.yaml"
    e = error_of(d, base_dir=tmp_path)
    assert e.field == "path" and "nothing-here.path.yaml" in e.problem and "does not exist" in e.problem
    (tmp_path / "a-dir.path.yaml").mkdir()
    d["path"] = "a-dir.path.yaml"
    e = error_of(d, base_dir=tmp_path)
    assert e.field == "path" and "not a regular file" in e.problem


# ---------------------------------------------------------------------------------------------
# validation errors: one test per bad input, each checks the dotted field
# ---------------------------------------------------------------------------------------------

def _set(d, dotted, value):
    keys = re.findall(r"[^.\[\]]+", dotted)
    obj = d
    for k in keys[:-1]:
        obj = obj[int(k)] if isinstance(obj, list) else obj[k]
    last = keys[-1]
    if isinstance(obj, list):
        obj[int(last)] = value
    else:
        obj[last] = value


BAD = [
    # (where to put it, value, expected field, message fragment)
    ("colour", "red", "colour", "unknown field"),
    ("robot.colour", "red", "robot.colour", "unknown field"),
    ("robot.motor", {"torque": 1, "gearbox_ratio": 1, "winch_diameter": 1, "brand": "x"},
     "robot.motor.brand", "unknown field"),
    ("environment.objects[0].colour", "red", "environment.objects[0].colour", "unknown field"),
    ("environment.objects[0].type", "torus", "environment.objects[0]", "type"),
    ("robot.anchors[1]", [0.1, -0.1], "robot.anchors[1]", "exactly 3 entries, got 2"),
    ("robot.anchors", [], "robot.anchors", "at least 1"),
    ("robot.n_cables", 7, "robot.anchors", "n_cables is 7"),
    ("layout.exit_points[2]", ["L/2", "W/2"], "layout.exit_points[2]", "exactly 3 entries"),
    ("robot.anchors[0][1]", float("nan"), "robot.anchors[0][1]", "finite"),
    ("robot.anchors[0][2]", float("inf"), "robot.anchors[0][2]", "finite"),
    ("layout.parameters.h.values[1]", float("inf"), "layout.parameters.h.values[1]", "finite"),
    ("layout.exit_points[1][0]", float("nan"), "layout.exit_points[1][0]", "finite"),
    ("task.mass", float("nan"), "task.mass", "finite"),
    ("task.mass", 0.0, "task.mass", "> 0"),
    ("layout.parameters.h.values", [], "layout.parameters.h.values", "at least 1"),
    ("layout.parameters", {}, "layout.parameters", "at least 1"),
    ("layout.parameters.h.values", [1.5, 2.0, 1.5], "layout.parameters.h.values[2]", "duplicate"),
    ("layout.parameters.d", [0.0, 0.5, 0.5 + 1e-12], "layout.parameters.d.values[2]", "duplicate"),
    ("robot.stiffness", 0.0, "robot.stiffness[0]", "positive"),
    ("robot.stiffness", [1e5, 1e5, 1e5, -1.0, 1e5, 1e5], "robot.stiffness[3]", "positive"),
    ("robot.stiffness", [1e5, 1e5], "robot.stiffness", "6 entries"),
    ("robot.stiffness", [1e5, "x", 1e5, 1e5, 1e5, 1e5], "robot.stiffness[1]", "number"),
    ("robot.tension_max", 0.0, "robot.tension_max[0]", "positive"),
    ("robot.tension_max", -5.0, "robot.tension_max[0]", "positive"),
    ("robot.tension_min", 2000.0, "robot.tension_max[0]", "exceed tension_min"),
    ("robot.tension_min", -1.0, "robot.tension_min[0]", ">= 0"),
    ("robot.cable_diameter", -0.002, "robot.cable_diameter", "> 0"),
    ("layout.exit_points[0][1]", "-W/2 + q", "layout.exit_points[0][1]", "unknown name 'q'"),
    ("layout.exit_points[0][1]", "__import__('os')", "layout.exit_points[0][1]", "not allowed"),
    ("layout.exit_points[0][1]", "W.real", "layout.exit_points[0][1]", "not allowed"),
    ("layout.exit_points[0][1]", "W/", "layout.exit_points[0][1]", "invalid expression"),
    ("layout.exit_points[0][1]", "W/(h-h)", "layout.exit_points[0][1]", "NaN or infinity"),
    ("layout.exit_points[0][1]", [1], "layout.exit_points[0][1]", "number or an arithmetic"),
    ("layout.exit_points[0][2]", "h + 1", "layout.exit_points[0][2]", "outside layout.base"),
    ("layout.base.min[0]", "-L/2 + h", "layout.base.min[0]", "only constants"),
    ("layout.base.max[2]", -1.0, "layout.base.max[2]", "must exceed"),
    ("layout.constants.d", 1.0, "layout.parameters.d", "same name as a constant"),
    ("layout.parameters.2x", [1.0], "layout.parameters.2x", "not a valid name"),
    ("robot.anchors[3]", [0.1, -0.1, 0.001], "robot.anchors[3]", "closer than the cable diameter"),
    ("task.position_error_max", [0.001, 0.0, 0.001], "task.position_error_max[1]", "positive"),
    ("task.orientation_error_max", [0.01, 0.01], "task.orientation_error_max", "3 entries"),
    ("task.gravity", [0, 0], "task.gravity", "exactly 3"),
    ("environment.objects[0].size", [0.5, 0.0, 0.3], "environment.objects[0].size[1]", "> 0"),
    ("environment.objects[0]", {"type": "cylinder", "p0": [0, 0, 0], "p1": [0, 0, 0], "radius": 1},
     "environment.objects[0].p1", "differ from p0"),
    ("environment.objects[0]", {"type": "mesh", "file": "missing.stl"},
     "environment.objects[0].file", "does not exist"),
    ("environment.objects[0]", {"type": "sphere", "radius": 0.1, "pose": {"position": [0, 0, "a"]}},
     "environment.objects[0].pose.position[2]", "number"),
]


@pytest.mark.parametrize("where, value, field, fragment", BAD, ids=[f"{b[0]}={b[1]!r}"[:60] for b in BAD])
def test_validation_error(where, value, field, fragment, tmp_path):
    d = small_problem()
    _set(d, where, value)
    e = error_of(d, base_dir=tmp_path)
    assert e.field == field, str(e)
    assert fragment in e.problem, str(e)
    assert str(e).startswith(field)


def test_missing_fields():
    for key in ("robot", "layout", "task"):
        d = small_problem()
        del d[key]
        e = error_of(d)
        assert e.field == key and "missing" in e.problem
    d = small_problem()
    del d["task"]["position_error_max"]
    assert error_of(d).field == "task.position_error_max"
    d = small_problem()
    del d["robot"]["tension_max"]
    assert error_of(d).field == "robot.tension_max"


def test_number_of_exit_points_must_be_m():
    d = small_problem()
    d["layout"]["exit_points"].pop()
    e = error_of(d)
    assert e.field == "layout.exit_points"
    assert "5 exit points" in e.problem and "6 cables" in e.problem


def test_several_errors_are_all_reported():
    d = small_problem()
    d["robot"]["colour"] = "red"
    d["task"]["mass"] = -1
    e = error_of(d)
    fields = [f for f, _ in e.errors]
    assert "robot.colour" in fields and "task.mass" in fields
    assert "also" in e.problem


def test_tension_max_and_motor_are_exclusive():
    d = small_problem()
    d["robot"]["motor"] = {"torque": 1.0, "gearbox_ratio": 1.0, "winch_diameter": 0.1}
    assert error_of(d).field == "robot.tension_max"
    d = small_problem()
    d["robot"]["tension_safety_factor"] = 2.0
    assert error_of(d).field == "robot.tension_safety_factor"


def test_yaml_syntax_error(tmp_path):
    f = tmp_path / "broken.yaml"
    f.write_text("name: x\nrobot: {anchors: [1, 2\n")
    with pytest.raises(ProblemError, match=r"YAML syntax error at line \d+, column \d+") as e:
        load_problem(f)
    assert e.value.field == str(f)
    with pytest.raises(ProblemError, match="YAML syntax error"):
        parse_problem("a: [1,\n")
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    with pytest.raises(ProblemError, match="must be a YAML mapping"):
        load_problem(tmp_path / "list.yaml")


def test_file_not_found_and_unknown_case(tmp_path):
    with pytest.raises(UnknownCaseError, match="tubular-inner, tubular-outer"):
        load_problem(tmp_path / "nope.yaml")
    with pytest.raises(UnknownCaseError, match="bundled cases: .*tubular-outer"):
        load_problem("tubular-middle")
    with pytest.raises(UnknownCaseError):
        model.bundled_case_path("tubular-middle")


def test_mesh_that_is_not_a_mesh(tmp_path):
    (tmp_path / "junk.stl").write_bytes(b"solid nothing\nendsolid nothing\n")
    d = small_problem()
    d["environment"]["objects"] = [{"type": "mesh", "file": "junk.stl"}]
    e = error_of(d, base_dir=tmp_path)
    assert e.field == "environment.objects[0].file"


def test_problem_file_relative_mesh(tmp_path):
    sub = tmp_path / "cell"
    sub.mkdir()
    trimesh.creation.box(extents=[0.2, 0.2, 0.2]).export(sub / "obstacle.stl")
    d = small_problem()
    d["environment"]["objects"].append({"type": "mesh", "file": "obstacle.stl"})
    (sub / "prob.yaml").write_text(yaml.safe_dump(d))
    p = load_problem(str(sub / "prob.yaml"))
    assert p.source == (sub / "prob.yaml").resolve()
    assert p.environment.objects[-1].path == (sub / "obstacle.stl").resolve()


# ---------------------------------------------------------------------------------------------
# the user's own robot of docs/problem-format.md
# ---------------------------------------------------------------------------------------------

def doc_example() -> str:
    text = DOC.read_text()
    m = re.search(r"<!-- example:begin -->\s*```yaml\n(.*?)```\s*<!-- example:end -->", text, re.S)
    assert m, "docs/problem-format.md lost its example block"
    return m.group(1)


def test_doc_example_loads(tmp_path):
    (tmp_path / "cell.yaml").write_text(doc_example())
    trimesh.creation.cylinder(radius=0.15, height=0.8).export(tmp_path / "column.stl")
    p = load_problem(tmp_path / "cell.yaml")
    cs = p.configurations()
    assert p.robot.n_cables == 8
    assert cs.n_configs == int(np.prod([len(v) for v in cs.parameter_values]))
    lo, hi = p.layout.base_bounds
    assert_allclose(hi - lo, [3.0, 2.0, 2.5])
    kinds = sorted(o.type for o in p.environment.objects)
    assert "box" in kinds and "mesh" in kinds
    assert len(p.environment.meshes()) == 1


# ---------------------------------------------------------------------------------------------
# rcdpr.model.expr: the safe evaluator against Python's own arithmetic
# ---------------------------------------------------------------------------------------------

_NAMES = {"a": 1.5, "b": -2.0, "c": 0.25}


@st.composite
def arith(draw, depth=0):
    if depth > 3 or draw(st.booleans()):
        return draw(st.sampled_from(["a", "b", "c", "2", "0.5", "3.25"]))
    kind = draw(st.sampled_from(["+", "-", "*", "/", "neg"]))
    if kind == "neg":
        return f"-({draw(arith(depth + 1))})"
    return f"({draw(arith(depth + 1))}) {kind} ({draw(arith(depth + 1))})"


@given(arith())
def test_expression_matches_python(text):
    try:
        expected = eval(text, {"__builtins__": {}}, dict(_NAMES))  # trusted, generated text
    except ZeroDivisionError:
        expected = None
    got = Expression(text)(_NAMES)
    if expected is None:
        assert not np.isfinite(got)
    else:
        assert got == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_expression_vectorized_and_power():
    e = Expression("-x**2 / 2 + y")
    x = np.linspace(-1, 1, 5)
    assert_allclose(e({"x": x, "y": 1.0}), -x ** 2 / 2 + 1.0)
    assert e.names == {"x", "y"}
    assert Expression("2 ** -1")({}) == 0.5


@pytest.mark.parametrize("text", ["f(1)", "a.b", "a[0]", "a if b else c", "a < b", "lambda: 1",
                                  "True", "'s'", "a % 2", "a // 2", "[1]", "1 +", ""])
def test_expression_rejects(text):
    with pytest.raises(ExpressionError):
        Expression(text)


def test_expression_unknown_name():
    with pytest.raises(ExpressionError, match="unknown name 'z'"):
        Expression("z + 1")({"a": 1})
