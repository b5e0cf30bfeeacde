"""Tests of rcdpr.constraints.diagnosis, the inside tests of the obstacles and the path checks.

Every answer is checked against an independent computation: per-cable nearest objects against
dense sampling of points along the cable with point-to-solid distances written out here;
nearest cables against dense sampling of both cables; the capacity-margin culprit against the
compiled margin and, for a negative margin, against one LP of the limiting vertex alone; the
per-object map counts against a pose-by-pose loop; the inside tests against the distance
functions of :mod:`rcdpr.constraints.collision` and dense random points; and the CLI outputs
against the library.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from numpy.testing import assert_allclose, assert_array_equal

from rcdpr.cli import main
from rcdpr.constraints import collision, statics, wrench
from rcdpr.constraints import diagnosis as D
from rcdpr.constraints.evaluate import CONSTRAINT_BITS, _constraint_inputs, failed_names
from rcdpr.errors import PathError
from rcdpr.model import load_problem, parse_problem
from rcdpr.model.environment import winding_number
from rcdpr.rotations import rpy_to_matrix

from maputil import outer_case_data, sub_path
from test_model import small_problem as model_small_problem

RPY = [0.3, -0.2, 0.7]


def objects(mesh_file="box.stl"):
    """One object of every type, placed where the cables of :func:`small_problem` pass."""
    return [
        {"type": "box", "name": "crate", "size": [0.5, 0.4, 0.3],
         "pose": {"position": [0.0, 0.0, 0.15], "rpy": [0.0, 0.0, 0.4]}},
        {"type": "sphere", "name": "ball", "center": [0.5, -0.5, 1.0], "radius": 0.25},
        {"type": "capsule", "name": "pipe", "p0": [-1.2, 0.6, 0.8], "p1": [-0.3, 0.9, 1.8],
         "radius": 0.05},
        {"type": "cylinder", "name": "drum", "p0": [0.0, 0.0, 0.0], "p1": [0.0, 0.0, 0.5],
         "radius": 0.2, "pose": {"position": [-0.9, -0.7, 0.9], "rpy": RPY}},
        {"type": "mesh", "name": "machine", "file": mesh_file,
         "pose": {"position": [1.0, 0.6, 1.2], "rpy": [0.1, 0.5, -0.3]}},
        {"type": "capsule", "p0": [2.0, 2.0, 2.0], "p1": [2.1, 2.0, 2.0], "radius": 0.01},  # far, unnamed
    ]


def small_problem(tmp_path, path=None) -> dict:
    """The 6-cable problem of test_model with :func:`objects` (and a box STL) as environment."""
    trimesh.creation.box(extents=[0.3, 0.2, 0.4]).export(tmp_path / "box.stl")
    d = model_small_problem()
    d["environment"] = {"objects": objects()}
    if path is not None:
        d["path"] = path
    return d


@pytest.fixture()
def small(tmp_path):
    return parse_problem(small_problem(tmp_path), base_dir=tmp_path)


# ----------------------------------------------------------------------------- point distances
# independent point-to-solid distances (0 inside), world frame, for the sampling references
def _pt_segment(x, a, b):
    d = b - a
    s = np.clip((x - a) @ d / (d @ d), 0.0, 1.0)
    return np.linalg.norm(x - a - s[:, None] * d, axis=-1)


def _pt_box(x, centre, R, half):
    q = (x - centre) @ R
    return np.linalg.norm(np.maximum(np.abs(q) - half, 0.0), axis=-1)


def point_distances(x, problem):
    """(k, n_objects) distances from points x (k, 3) to every object, computed directly."""
    out = []
    for o in problem.environment.objects:
        if o.type == "sphere":
            out.append(np.maximum(np.linalg.norm(x - o.pose.apply(o.center), axis=-1) - o.radius, 0))
        elif o.type == "capsule":
            out.append(np.maximum(_pt_segment(x, o.pose.apply(o.p0), o.pose.apply(o.p1)) - o.radius, 0))
        elif o.type == "cylinder":
            a, b = o.pose.apply(o.p0), o.pose.apply(o.p1)
            H = np.linalg.norm(b - a)
            u = (b - a) / H
            h = (x - a) @ u
            rho = np.linalg.norm(x - a - h[:, None] * u, axis=-1)
            out.append(np.hypot(np.maximum(np.maximum(-h, h - H), 0), np.maximum(rho - o.radius, 0)))
        elif o.type == "box":
            out.append(_pt_box(x, np.asarray(o.pose.position), o.pose.rotation, np.asarray(o.size) / 2))
        else:  # the box mesh: extents [0.3, 0.2, 0.4], centred at its pose
            out.append(_pt_box(x, np.asarray(o.pose.position), o.pose.rotation, np.array([0.15, 0.1, 0.2])))
    return np.stack(out, axis=-1)


def random_cables(n, seed):
    rng = np.random.default_rng(seed)
    a = rng.uniform([-1.5, -1.0, 0.0], [1.5, 1.0, 2.5], (n, 3))
    b = rng.uniform([-1.2, -0.9, 0.1], [1.2, 0.9, 2.0], (n, 3))
    return a, b


N_SAMPLES = 4001


def test_cable_object_distances_vs_dense_sampling(small):
    a, b = random_cables(150, 1)
    d = D.cable_object_distances(a, b, small.environment)
    assert d.shape == (150, len(small.environment.objects))
    s = np.linspace(0.0, 1.0, N_SAMPLES)
    step = np.linalg.norm(b - a, axis=-1) / (N_SAMPLES - 1)
    for k in range(len(a)):
        pts = a[k] + s[:, None] * (b[k] - a[k])
        brute = point_distances(pts, small).min(axis=0)  # >= true distance, within step / 2
        assert np.all(brute >= d[k] - 1e-9)
        assert np.all(brute <= d[k] + step[k] / 2 + 1e-9)
    # the minimum over objects is the constraint's environment distance (§3.5.3)
    assert_allclose(d.min(axis=1), collision.environment_min_distance(a, b, small.environment), atol=1e-12)
    # several cables do reach objects of each type (not a test of far-away objects only)
    assert np.all((d[:, :5] == 0).any(axis=0))


def test_nearest_object_and_cable_per_cable_vs_brute_force(small):
    cs = small.configurations()
    rng = np.random.default_rng(2)
    n = 40
    j = rng.integers(0, cs.n_configs, n)
    pos = rng.uniform([-0.8, -0.6, 0.4], [0.8, 0.6, 1.6], (n, 3))
    rot = np.broadcast_to(np.eye(3), (n, 3, 3))
    dg = D.diagnose_poses(small, j, pos, rot)
    exits = cs.exit_points(j)
    g = statics.cable_geometry(exits, pos, rot, small.robot.anchors)
    B = pos[:, None, :] + g.r
    s = np.linspace(0.0, 1.0, 801)
    for k in range(n):
        for i in range(6):
            pts = exits[k, i] + s[:, None] * (B[k, i] - exits[k, i])
            brute = point_distances(pts, small).min(axis=0)
            step = np.linalg.norm(B[k, i] - exits[k, i]) / 800
            assert brute.min() == pytest.approx(dg.object_distance[k, i], abs=step / 2 + 1e-9)
            # the reported object attains the minimum (up to the sampling error)
            assert brute[dg.nearest_object[k, i]] <= brute.min() + step + 1e-9
            # nearest other cable: dense sampling of both segments
            dd = np.full(6, np.inf)
            for other in set(range(6)) - {i}:
                q = exits[k, other] + s[::8, None] * (B[k, other] - exits[k, other])
                dd[other] = np.linalg.norm(pts[::8, None] - q[None], axis=-1).min()
            # samples 1/100 of each cable apart: sampled distances exceed the true ones by at
            # most half a spacing on each cable (< 3 cm here)
            tol = 0.5 * (np.linalg.norm(B[k] - exits[k], axis=-1).max() / 50)
            assert dg.cable_distance[k, i] <= dd.min() + 1e-9
            assert dd.min() <= dg.cable_distance[k, i] + tol
            assert dd[dg.nearest_cable[k, i]] <= dd.min() + tol
            assert dg.cable_distances[k, i, dg.nearest_cable[k, i]] == dg.cable_distance[k, i]
    ev = dg.evaluation
    assert_allclose(dg.object_distance.min(axis=1), ev.environment_min_distance, atol=1e-12)
    assert_allclose(dg.cable_distance.min(axis=1), ev.cable_cable_min_distance, atol=1e-12)


def test_no_obstacles_gives_no_object(tmp_path):
    d = small_problem(tmp_path)
    d["environment"] = {"objects": []}
    p = parse_problem(d, base_dir=tmp_path)
    dg = D.diagnose_poses(p, [0], [[0.0, 0.0, 1.0]])
    assert np.all(dg.nearest_object == -1) and np.all(np.isinf(dg.object_distance))
    assert all(c["nearest_object"] is None and c["object_distance"] is None
               for c in D.cables(p, dg, 0))


# ----------------------------------------------------------------------------- culprits
@pytest.fixture(scope="module")
def outer():
    return load_problem("tubular-outer")


@pytest.fixture(scope="module")
def outer_sample(outer):
    path = outer.discretized_path()
    rng = np.random.default_rng(0)
    n = 250
    j = rng.integers(0, outer.configurations().n_configs, n)
    j[:60] = rng.choice([359, 358, 239, 959, 479], 60)  # good configurations: feasible poses too
    i = rng.integers(0, path.n_points, n)
    return j, path.positions[i], path.rotations[i], D.diagnose_poses(outer, j, path.positions[i],
                                                                     path.rotations[i])


def test_margin_culprit_matches_margin_and_certifies_infeasibility(outer, outer_sample):
    j, pos, rot, dg = outer_sample
    mc, ev = dg.margin, dg.evaluation
    fin = np.isfinite(ev.capacity_margin)
    assert_array_equal(np.isfinite(mc.margin), fin)
    assert_allclose(mc.margin[fin], ev.capacity_margin[fin], rtol=1e-9, atol=1e-7)
    c = _constraint_inputs(outer)
    exits = outer.configurations().exit_points(j)
    g = statics.cable_geometry(exits, pos, rot, c["anchors"])
    W = statics.wrench_matrix(g.unit, g.r)
    Wn = wrench.normalize_wrench_matrix(W, c["r_g"])
    X = -wrench.normalize_wrench(c["required"], c["r_g"])
    neg = np.flatnonzero(fin & (mc.margin < -1e-6))
    pos_ = np.flatnonzero(fin & (mc.margin > 1e-6))
    assert neg.size > 10 and pos_.size > 10
    for k in np.flatnonzero(fin):
        n = mc.normal[k]
        col = n @ Wn[k]                                   # (m,)
        free = np.zeros(col.shape, bool)
        free[mc.facet_cables[k]] = True
        assert_allclose(col[free], 0.0, atol=1e-9)         # the facet's own cables are free on it
        assert_array_equal(mc.at_max[k] | mc.at_min[k], ~free & (col != 0))
        support = np.where(col > 0, c["tau_max"], c["tau_min"]) @ col
        assert support - n @ X[mc.vertex[k]] == pytest.approx(mc.margin[k], abs=1e-6)
    # a negative margin: the limiting vertex alone cannot be balanced (one LP each)
    lp = [wrench.wrench_feasible_lp(W[k:k + 1], c["tau_min"], c["tau_max"],
                                    c["required"][mc.vertex[k]][None])[0] for k in neg[:15]]
    assert not any(lp)


def test_violations_name_every_failed_constraint_and_its_culprit(outer, outer_sample):
    _, _, _, dg = outer_sample
    ev = dg.evaluation
    c = _constraint_inputs(outer)
    seen = set()
    for k in range(len(ev)):
        v = D.violations(outer, dg, k)
        assert [x["constraint"] for x in v] == failed_names(int(ev.failed[k]))
        for x in v:
            seen.add(x["constraint"])
            assert x["culprit"]
            if x["constraint"] == "environment_collision":
                got = {(h["cable"], h["object"]["index"]) for h in x["collisions"]}
                want = {tuple(map(int, p)) for p in np.argwhere(dg.object_distances[k] < c["diameter"] / 2)}
                assert got == want and got
                assert all(h["distance"] < c["diameter"] / 2 for h in x["collisions"])
            elif x["constraint"] == "cable_interference":
                assert x["pairs"] and all(p[2] < c["diameter"] for p in x["pairs"])
                assert x["pairs"][0][2] == pytest.approx(ev.cable_cable_min_distance[k], abs=1e-12)
            elif x["constraint"] == "pose_error" and x["axes"]:
                for a in x["axes"]:
                    assert a["value"] > a["limit"]
            elif x["constraint"] == "wrench_feasibility" and x["margin"] is not None:
                assert x["margin"] <= 0 and x["vertex_wrench"] == c["required"][x["vertex"]].tolist()
    assert seen == set(CONSTRAINT_BITS)


# ----------------------------------------------------------------------------- map counts
def test_object_collision_counts_vs_pose_by_pose(tmp_path):
    from rcdpr.mapping.engine import compute_map

    data, src = outer_case_data({"v1": [-2.1, -1.1, 1.35], "v2": [0.6, 2.4], "v3": [1.1, 2.1],
                                 "v4": [0.35, 3.4]})
    p = parse_problem(data, source=src)
    path = sub_path(p, 6)
    fmap = compute_map(p, path, workers=1)
    res = D.object_collision_counts(p, fmap.failed, path.positions, path.rotations)
    n_c, n_p = fmap.failed.shape
    jj, ii = np.meshgrid(np.arange(n_c), np.arange(n_p), indexing="ij")
    jj, ii = jj.ravel(), ii.ravel()
    exits = p.configurations().exit_points(jj)
    g = statics.cable_geometry(exits, path.positions[ii], path.rotations[ii], p.robot.anchors)
    B = path.positions[ii][:, None, :] + g.r
    c0, c1, r = p.environment.capsules()
    d = collision.segment_capsule_distance(exits, B, c0, c1, r)   # numpy reference, (n, m, n_caps)
    hit = (d < p.robot.cable_diameter / 2).any(axis=1)           # (n, n_caps)
    env_failed = (fmap.failed.ravel() & CONSTRAINT_BITS["environment_collision"]) != 0
    assert_array_equal(hit.any(axis=1), env_failed)
    caps = p.environment.indices("capsule")
    assert len(caps) == len(p.environment.objects)
    assert res["colliding"] == env_failed.sum() > 0
    for col, k in enumerate(caps):
        o = res["objects"][k]
        assert o["poses"] == hit[:, col].sum()
        assert o["only"] == (hit[:, col] & (hit.sum(axis=1) == 1)).sum()
        cables = np.flatnonzero((d[..., col] < p.robot.cable_diameter / 2).any(axis=0))
        assert o["cables"] == cables.tolist()
    assert sum(o["poses"] > 0 for o in res["objects"]) >= 3


# ----------------------------------------------------------------------------- inside tests
def test_contains_per_type_vs_distance_functions(small):
    rng = np.random.default_rng(3)
    x = rng.uniform([-1.6, -1.1, -0.1], [1.6, 1.1, 2.0], (30000, 3))
    d = D.cable_object_distances(x, x, small.environment)   # zero-length segments: point distances
    for k, o in enumerate(small.environment.objects):
        inside = o.contains(x)
        touching = d[:, k] == 0.0
        # a random point is on the surface with probability 0: inside == distance 0
        assert_array_equal(inside, touching, err_msg=o.type)
        if k < 5:
            assert inside.sum() > 20, o.type
    first = small.environment.first_inside(x)
    assert_array_equal(first, np.where(d.min(axis=1) == 0, np.argmax(d == 0, axis=1), -1))


def test_contains_is_strict_on_the_surface(small):
    from rcdpr.model.environment import Box, Capsule, Cylinder

    sphere = small.environment.objects[1]
    top = sphere.pose.apply(sphere.center) + [0, 0, sphere.radius]
    assert not sphere.contains(top)[0] and sphere.contains(top - [0, 0, 1e-6])[0]
    # points exactly on the surface (binary fractions) are outside, just below it inside
    for o, on, inward in [
            (Box(type="box", size=[0.5, 0.5, 0.5]), [0.25, 0.0, 0.125], [-1, 0, 0]),
            (Capsule(type="capsule", p0=[0, 0, 0], p1=[0, 0, 1], radius=0.25), [0, 0.25, 0.5], [0, -1, 0]),
            (Capsule(type="capsule", p0=[0, 0, 0], p1=[0, 0, 1], radius=0.25), [0, 0, 1.25], [0, 0, -1]),
            (Cylinder(type="cylinder", p0=[0, 0, 0], p1=[0, 0, 1], radius=0.25), [0, 0.25, 0.5], [0, -1, 0]),
            (Cylinder(type="cylinder", p0=[0, 0, 0], p1=[0, 0, 1], radius=0.25), [0, 0.125, 1.0], [0, 0, -1])]:
        assert not o.contains(on)[0], o.type
        assert o.contains(np.add(on, 1e-6 * np.array(inward)))[0], o.type


def test_mesh_contains_vs_sphere_and_open_mesh(tmp_path):
    ico = trimesh.creation.icosphere(subdivisions=3, radius=0.5)
    ico.export(tmp_path / "ball.stl")
    open_mesh = trimesh.Trimesh(ico.vertices, ico.faces[:-20])
    open_mesh.export(tmp_path / "open.stl")
    d = small_problem(tmp_path)
    d["environment"] = {"objects": [
        {"type": "mesh", "file": "ball.stl", "pose": {"position": [0.2, 0.1, 1.0]}},
        {"type": "mesh", "file": "open.stl", "pose": {"position": [0.2, 0.1, 1.0]}}]}
    p = parse_problem(d, base_dir=tmp_path)
    rng = np.random.default_rng(4)
    x = rng.uniform(-0.6, 0.6, (3000, 3)) + [0.2, 0.1, 1.0]
    r = np.linalg.norm(x - [0.2, 0.1, 1.0], axis=-1)
    clear = np.abs(r - 0.5) > 0.01                   # icosphere within 0.5 * (1 - cos 4.6 deg) of the sphere
    inside = p.environment.objects[0].contains(x)
    assert_array_equal(inside[clear], (r < 0.5)[clear])
    assert not p.environment.objects[1].contains(x).any()   # not watertight: no solid


def test_winding_number_of_an_icosphere():
    """(The kernel against the numpy form: tests/test_mesh.py::test_winding_numbers_and_inside.)"""
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=0.7)
    x = np.random.default_rng(5).uniform(-1.0, 1.0, (400, 3))
    w = winding_number(x, mesh.triangles)
    r = np.linalg.norm(x, axis=1)   # the icosphere lies between 0.6 and 0.7 from the centre
    assert np.all(np.abs(w[r < 0.6] - 1) < 1e-9) and np.all(np.abs(w[r > 0.7]) < 1e-9)
    assert (r < 0.6).sum() > 20 and (r > 0.7).sum() > 20


# ----------------------------------------------------------------------------- path checks
PATH = {"via_points": {"A": [0.8, 0.7, 0.5], "B": [0.8, -0.7, 0.5]}, "segments": [["A", "B"]],
        "n_points": 15}


@pytest.mark.parametrize("k, point", [(0, [0.0, 0.0, 0.2]), (1, [0.52, -0.45, 1.02]),
                                      (2, [-0.75, 0.75, 1.3]), (3, None), (4, [1.0, 0.6, 1.25])])
def test_via_point_inside_an_obstacle_is_an_error_naming_it(tmp_path, k, point):
    d = small_problem(tmp_path)
    if point is None:  # the cylinder's centre
        point = (np.array([-0.9, -0.7, 0.9]) + rpy_to_matrix(RPY) @ [0, 0, 0.25]).tolist()
    d["path"] = {**PATH, "via_points": {"A": PATH["via_points"]["A"], "B": point}}
    with pytest.raises(PathError) as info:
        parse_problem(d, base_dir=tmp_path)
    e = info.value
    assert e.field == "path.via_points.B"
    assert f"environment.objects[{k}]" in e.problem and repr(objects()[k]["name"]) in e.problem


def test_path_point_inside_an_obstacle_is_an_error_naming_it(tmp_path):
    # both via points clear of the crate, the segment between them through it
    d = small_problem(tmp_path, {**PATH, "via_points": {"A": [0.0, 0.9, 0.2], "B": [0.0, -0.9, 0.2]}})
    p = parse_problem(d, base_dir=tmp_path)       # loads: the via points are outside
    with pytest.raises(PathError) as info:
        p.discretized_path()
    e = info.value
    assert e.field.startswith("path.points[") and "crate" in e.problem and "segment [A, B]" in e.problem
    k = int(e.field[len("path.points["):-1])
    from rcdpr.path import build_path
    x = build_path(p.path, np.eye(3)).positions
    assert p.environment.objects[0].contains(x[k])[0]
    assert not p.environment.objects[0].contains(x[:k]).any()


def test_path_clear_of_obstacles_and_on_a_surface_is_accepted(tmp_path):
    d = small_problem(tmp_path, PATH)
    assert parse_problem(d, base_dir=tmp_path).discretized_path().n_points == 15
    top = [0.5, -0.5, 1.25]   # on the ball's surface (exactly, in binary): allowed
    d = small_problem(tmp_path, {**PATH, "via_points": {"A": [0.5, -0.5, 1.75], "B": top}})
    parse_problem(d, base_dir=tmp_path).discretized_path()


@pytest.mark.parametrize("case", ["tubular-outer", "tubular-inner"])
def test_bundled_paths_are_clear_of_the_structure(case):
    p = load_problem(case)
    assert (p.environment.first_inside(p.discretized_path().positions) == -1).all()


# ----------------------------------------------------------------------------- CLI
def test_cli_evaluate_json_and_text_report_the_diagnosis(capsys, tmp_path, outer):
    path = outer.discretized_path()
    # C359 (v1 = -2.1, v4 = 3.4): cable 0 runs from a1 = (-2.1, -3.5, 3.4) to the anchor
    # p + (-0.135, -0.1, -0.125); with p = (0, -2, z) it crosses y = -2.5 (the south frame) at
    # 1/1.4 of its length, at the top tube's axis height 1.30 m for z = 0.585 m: z = 0.6 m puts
    # it through frame-s-top (objects[1])
    qs = [{"config": 359, "position": [0.0, -2.0, 0.6]},
          {"config": 0, "position": [0.0, 0.0, 0.3]},
          {"config": 359, "position": path.positions[100].tolist()}]
    f = tmp_path / "q.json"
    f.write_text(json.dumps(qs))
    assert main(["evaluate", "tubular-outer", "--queries", str(f)]) == 0
    res = json.loads(capsys.readouterr().out)
    pos = np.array([q["position"] for q in qs])
    dg = D.diagnose_poses(outer, [359, 0, 359], pos)
    for k, r in enumerate(res):
        cab = r["diagnosis"]["cables"]
        assert [c["nearest_object"]["index"] for c in cab] == dg.nearest_object[k].tolist()
        assert [c["nearest_cable"] for c in cab] == dg.nearest_cable[k].tolist()
        assert_allclose([c["object_distance"] for c in cab], dg.object_distance[k], rtol=1e-12)
        assert [v["constraint"] for v in r["diagnosis"]["violations"]] == r["failed"]
    coll = res[0]["diagnosis"]["violations"][0]
    assert coll["constraint"] == "environment_collision"
    assert {h["cable"] for h in coll["collisions"]} == set(np.flatnonzero(dg.object_distance[0] < 0.002).tolist())
    assert main(["evaluate", "tubular-outer", "--queries", str(f), "--format", "text"]) == 0
    out = capsys.readouterr().out
    assert "environment_collision: cable 0 -> environment.objects[1] (capsule 'frame-s-top') 0 mm" in out
    assert "wrench_feasibility: rank W < 6" in out
    assert "objects[1] (capsule 'frame-s-top')" in out.splitlines()[4]  # cable 0's row


def test_cli_evaluate_reports_a_platform_inside_an_obstacle(capsys, tmp_path, small):
    f = tmp_path / "q.json"
    f.write_text(json.dumps([{"config": 0, "position": [0.5, -0.5, 1.0]}]))
    (tmp_path / "p.yaml").write_text(json.dumps(small_problem(tmp_path)))
    assert main(["evaluate", str(tmp_path / "p.yaml"), "--queries", str(f), "--format", "text"]) == 0
    assert "the platform point lies inside environment.objects[1] (sphere 'ball')" in capsys.readouterr().out


def test_cli_map_diagnose_counts_per_object(capsys, tmp_path):
    import yaml

    data, src = outer_case_data({"v1": [-2.1, 1.35], "v2": [0.6, 2.4], "v3": [2.1], "v4": [0.35, 3.4]})
    data["path"] = yaml.safe_load(src.with_name("tubular-outer.path.yaml").read_text())
    data["path"]["n_points"], data["path"]["spacing"] = 120, None
    f = tmp_path / "outer-small.yaml"
    f.write_text(yaml.safe_dump(data))
    code = main(["map", str(f), "--out", str(tmp_path), "--cache-dir", str(tmp_path / "c"),
                 "--no-plot", "--quiet", "--diagnose", "--workers", "1"])
    out = capsys.readouterr().out
    assert code == 0, out
    p = load_problem(f)
    from rcdpr.mapping.lookup import cached_map
    from rcdpr.mapping.store import MapStore

    path, _, _, fmap = cached_map(p, None, None, MapStore(tmp_path / "c"))
    res = D.object_collision_counts(p, fmap.failed, path.positions, path.rotations)
    lines = [line for line in out.splitlines() if line.startswith("  environment.objects[")]
    hit = [o for o in res["objects"] if o["poses"]]
    assert len(lines) == len(hit) > 0
    for o in hit:
        row = next(line for line in lines if line.startswith(f"  {p.environment.label(o['index'])} "))
        assert f" {o['poses']} (" in row and f"only this object: {o['only']:>9}" in row
    assert f"({res['colliding']} poses fail environment_collision" in out


def test_object_collision_counts_with_every_object_type(tmp_path):
    from rcdpr.mapping.engine import compute_map

    path = {"via_points": {"A": [0.8, 0.7, 0.5], "B": [0.8, -0.7, 0.5], "C": [-0.6, 0.0, 1.2]},
            "segments": [["A", "B"], ["B", "C"]], "n_points": 40}
    p = parse_problem(small_problem(tmp_path, path), base_dir=tmp_path)
    dp = p.discretized_path()
    fmap = compute_map(p, workers=1)
    res = D.object_collision_counts(p, fmap.failed, dp.positions, dp.rotations)
    n_c, n_p = fmap.failed.shape
    jj, ii = (a.ravel() for a in np.meshgrid(np.arange(n_c), np.arange(n_p), indexing="ij"))
    exits = p.configurations().exit_points(jj)
    g = statics.cable_geometry(exits, dp.positions[ii], dp.rotations[ii], p.robot.anchors)
    d = D.cable_object_distances(exits, dp.positions[ii][:, None, :] + g.r, p.environment)
    hit = (d < p.robot.cable_diameter / 2).any(axis=1)           # (poses, objects), no dedup
    assert res["colliding"] == ((fmap.failed.ravel() & CONSTRAINT_BITS["environment_collision"]) != 0).sum()
    assert [o["poses"] for o in res["objects"]] == hit.sum(axis=0).tolist()
    assert [o["only"] for o in res["objects"]] == (hit & (hit.sum(axis=1) == 1)[:, None]).sum(axis=0).tolist()
    types = {p.environment.objects[k].type for k in np.flatnonzero(hit.any(axis=0))}
    assert {"mesh", "box"} <= types and len(types) >= 3, types
