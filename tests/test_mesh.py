"""Cable-mesh distances (rcdpr.constraints.mesh): the fast threshold decision equals
the exact per-segment python-fcl distances, on the bundled structure as a mesh and on concave
watertight meshes; the exact segment-triangle kernel against fcl; the culling bound never
drops a segment closer than the threshold; the index cache; bad input.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_array_equal

from rcdpr.constraints import _mesh_kernels as kern
from rcdpr.constraints import mesh as M
from rcdpr.constraints.collision import environment_min_distance, environment_threshold
from rcdpr.errors import ProblemError
from rcdpr.model import _winding_kernel as W
from rcdpr.model import load_problem

coord = st.floats(-2.0, 2.0, allow_nan=False, allow_infinity=False)
point = st.tuples(coord, coord, coord).map(np.array)


def structure_mesh(sections=32):
    """The bundled structure (20 capsules of tubular-outer) triangulated, as one mesh."""
    return M.capsules_mesh(*load_problem("tubular-outer").environment.capsules(), sections=sections)


def l_shape():
    """A watertight concave L-shaped solid: two overlapping boxes."""
    a = trimesh.creation.box(extents=[2.0, 0.6, 0.5]).apply_translation([0.0, -0.7, 0.0])
    b = trimesh.creation.box(extents=[0.6, 2.0, 0.5]).apply_translation([-0.7, 0.0, 0.0])
    return trimesh.util.concatenate([a, b])


def brute_min(P0, P1, mesh):
    """Exact kernel against every triangle (no tree, no fan): (n,) distances to the surface."""
    tri = np.ascontiguousarray(mesh.triangles, dtype=float)
    out = np.empty(len(tri))
    best = np.empty(len(P0))
    for k in range(len(P0)):
        kern.seg_tri_dist_many(np.broadcast_to(P0[k], (len(tri), 3)), np.broadcast_to(P1[k], (len(tri), 3)),
                               tri, out)
        best[k] = out.min()
    return best


def fans(rng, center, n_fans, n_per_fan, spread):
    """Fans of segments: one start point each, end points on a short random walk (like path
    points), shape (n_fans, n_per_fan, 3) twice."""
    a = center + rng.uniform(-spread, spread, (n_fans, 1, 3))
    steps = rng.normal(0.0, 0.03, (n_fans, n_per_fan, 3))
    b = center + rng.uniform(-spread, spread, (n_fans, 1, 3)) + np.cumsum(steps, axis=1)
    return np.broadcast_to(a, b.shape).copy(), b


# ------------------------------------------------------------------------ exact kernel vs fcl
@settings(max_examples=200, deadline=None)
@given(point, point, point, point, point)
def test_segment_triangle_kernel_equals_fcl(p0, p1, a, b, c):
    tri = np.array([a, b, c])
    if np.linalg.norm(np.cross(b - a, c - a)) < 1e-6:
        return  # fcl's BVH wants a proper triangle; degenerate ones are tested below
    mesh = trimesh.Trimesh(tri, [[0, 1, 2]], process=False)
    out = np.empty(1)
    kern.seg_tri_dist_many(p0[None], p1[None], tri[None], out)
    assert out[0] == pytest.approx(M.segment_mesh_distance(p0, p1, [mesh])[0], abs=1e-9)


def test_segment_triangle_kernel_special_cases():
    tri = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    cases = [  # (p0, p1, exact)
        ([0.2, 0.2, -1], [0.2, 0.2, 1], 0.0),  # through the face
        ([0.2, 0.2, 0.3], [0.2, 0.2, 0.3], 0.3),  # a point above the face
        ([0.2, 0.2, 0.3], [0.1, 0.1, 0.3], 0.3),  # parallel above the face
        ([-1, 2, 0], [2, -1, 0], 0.0),  # in the plane, across the hypotenuse
        ([2, 2, 0], [3, 3, 0], np.sqrt(2) * 1.5),  # in the plane, beyond the hypotenuse
        ([-1, -1, 1], [-1, -1, 2], np.sqrt(3)),  # above beyond the vertex a
        ([0.5, -1, 1], [0.5, 1, 1], 1.0),  # skew, crossing above the edge ab
    ]
    for p0, p1, exact in cases:
        out = np.empty(1)
        kern.seg_tri_dist_many(np.array([p0], float), np.array([p1], float), tri[None], out)
        assert out[0] == pytest.approx(exact, abs=1e-15), (p0, p1)
    # degenerate (collinear) triangle: the distance to its edges
    flat = np.array([[[0.0, 0, 0], [1, 0, 0], [2, 0, 0]]])
    out = np.empty(1)
    kern.seg_tri_dist_many(np.array([[1.0, 1, 0]]), np.array([[1.0, 2, 0]]), flat, out)
    assert out[0] == pytest.approx(1.0, abs=1e-15)


def test_kernel_equals_fcl_near_the_structure():
    """Where it matters, near the tubes: the exact kernel and fcl agree far inside BAND_TOL."""
    mesh = structure_mesh()
    rng = np.random.default_rng(3)
    # segments from above the structure ending close to a tube surface
    c0, c1, r = load_problem("tubular-outer").environment.capsules()
    k = rng.integers(0, len(c0), 80)
    s = rng.uniform(0, 1, 80)[:, None]
    axis = c0[k] + s * (c1[k] - c0[k])
    off = rng.normal(size=(80, 3))
    off /= np.linalg.norm(off, axis=1, keepdims=True)
    b = axis + off * (r[k, None] + rng.uniform(-0.01, 0.02, (80, 1)))
    a = b + rng.uniform(-3, 3, (80, 3)) + [0, 0, 3]
    exact = brute_min(a, b, mesh)
    ref = M.segment_mesh_distance(a, b, [mesh])[:, 0]
    print("max |kernel - fcl| near the structure [m]:", np.max(np.abs(exact - ref)))
    assert np.max(np.abs(exact - ref)) < 1e-7
    assert 0.0 < np.mean(ref < 0.002) < 1.0


def winding_reference(x, tri):
    """The generalized winding number in numpy (the code the kernel replaced)."""
    a, b, c = (tri[None, :, k] - x[:, None] for k in range(3))
    la, lb, lc = (np.linalg.norm(v, axis=-1) for v in (a, b, c))
    num = np.einsum("kti,kti->kt", a, np.cross(b, c))
    den = (la * lb * lc + np.einsum("kti,kti->kt", a, b) * lc + np.einsum("kti,kti->kt", b, c) * la
           + np.einsum("kti,kti->kt", c, a) * lb)
    return np.arctan2(num, den).sum(-1) / (2.0 * np.pi)


def test_winding_numbers_and_inside():
    """Kernel = numpy reference; inside = the analytic solid away from the triangulation's
    shell (torus R = 0.8, r = 0.25; the structure's capsules r = 0.05)."""
    rng = np.random.default_rng(5)
    torus = trimesh.creation.torus(0.8, 0.25)
    x = rng.uniform(-1.2, 1.2, (500, 3)) * [1, 1, 0.4]
    c0, c1, r = load_problem("tubular-outer").environment.capsules()
    s = rng.uniform(0, 1, (300, 1))
    k = rng.integers(0, len(c0), 300)
    y = c0[k] + s * (c1[k] - c0[k]) + rng.uniform(-0.08, 0.08, (300, 3))
    from rcdpr.constraints.collision import segment_capsule_distance

    for mesh, pts, signed in [
        (torus, x, np.hypot(np.hypot(x[:, 0], x[:, 1]) - 0.8, x[:, 2]) - 0.25),
        (structure_mesh(8), y, segment_capsule_distance(y, y, c0, c1, 0 * r).min(-1) - r.max()),
    ]:
        tri = np.ascontiguousarray(mesh.triangles, dtype=float)
        ref = winding_reference(pts, tri)
        for entry in (W.winding_numbers, W.winding_numbers_parallel):   # serial and threaded
            w = np.empty(len(pts))
            entry(pts, tri, w)
            np.testing.assert_allclose(w, ref, atol=1e-9)
        inside = M.mesh_index(mesh).inside(pts)
        clear = np.abs(signed) > 0.02
        np.testing.assert_array_equal(inside[clear], signed[clear] < 0)
        assert 0 < inside[clear].sum() < clear.sum()


# ------------------------------------------------------------------------ culling bound
@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2 ** 32 - 1), st.sampled_from([0.002, 0.05, 0.3]),
       st.sampled_from([1, 4, 16, 50]))
def test_culling_never_drops_a_close_segment(seed, threshold, fan_size):
    """FREE only when every triangle is >= threshold + tol away, HIT only when some triangle is
    < threshold - tol away, BAND values exact: against the brute force over all triangles."""
    rng = np.random.default_rng(seed)
    mesh = [trimesh.creation.torus(0.8, 0.25), l_shape(), trimesh.creation.icosphere(2, 0.6)][seed % 3]
    a, b = fans(rng, np.zeros(3), 6, 20, 1.2)
    P0, P1 = a.reshape(-1, 3), b.reshape(-1, 3)
    index = M.mesh_index(mesh)
    tol = 1e-3  # wide, so that the band is populated too
    state = np.empty(len(P0), dtype=np.int8)
    value = np.empty(len(P0))
    kern.decide_fans(P0, P1, M._fans(P0, fan_size), threshold - tol, threshold + tol,
                     index.triangles, *index.boxes, *index.tree, state, value)
    exact = brute_min(P0, P1, mesh)
    assert np.all(exact[state == kern.FREE] >= threshold + tol)
    assert np.all(exact[state == kern.HIT] < threshold - tol)
    hit = state == kern.HIT
    assert np.all(value[hit] >= exact[hit] - 1e-15) and np.all(value[hit] < threshold - tol)
    band = state == kern.BAND
    np.testing.assert_array_equal(value[band], exact[band])
    undecided = (exact >= threshold - tol) & (exact < threshold + tol)
    np.testing.assert_array_equal(band, undecided)


# ------------------------------------------------------------------------ decision = reference
def assert_same_decision(a, b, meshes, threshold, **kw):
    stats = {}
    fast = M.segment_mesh_decided(a, b, meshes, threshold, stats=stats, **kw)
    ref = M.segment_mesh_distance(a, b, meshes)
    assert fast.shape == ref.shape
    np.testing.assert_array_equal(fast < threshold, ref < threshold)
    return stats, fast, ref


def test_decision_equals_reference_on_the_structure_mesh():
    """The bundled structure as one 40,960-triangle mesh, on real cables of the outer map
    (two cables, every 12th distinct exit point, every 6th path point)."""
    from rcdpr.constraints import statics
    from rcdpr.constraints.evaluate import _constraint_inputs

    p = load_problem("tubular-outer")
    mesh = structure_mesh()
    assert len(mesh.faces) == 40960
    path = p.discretized_path()
    pos, rot = path.positions[::6], path.rotations[::6]
    exits, _ = p.configurations().distinct_exit_points()
    anchors = _constraint_inputs(p)["anchors"]
    thr = environment_threshold(p.robot.cable_diameter)
    totals = dict(hit=0, band=0, free=0)
    for c in (0, 5):
        u = np.asarray(exits[c], float).reshape(-1, 3)[::12]
        g = statics.cable_geometry(np.broadcast_to(u[:, None, None], (len(u), len(pos), 1, 3)),
                                   pos, rot, anchors[c:c + 1])
        b = pos[None] + g.r[:, :, 0]
        a = np.broadcast_to(u[:, None], b.shape)
        stats, _, _ = assert_same_decision(a, b, [mesh], thr)
        for k in totals:
            totals[k] += stats[k]
        # a wide band sends many segments to fcl: still the same decision
        stats, fast, ref = assert_same_decision(a, b, [mesh], thr, tol=0.9 * thr)
        band = (ref >= 0.1 * thr) & (ref < 1.9 * thr)
        assert stats["band"] == band.sum()
    assert totals["hit"] > 0 and totals["free"] > 0


@pytest.mark.parametrize("make", [lambda: trimesh.creation.torus(0.8, 0.25), l_shape],
                         ids=["torus", "L-shape"])
def test_decision_equals_reference_on_concave_watertight_meshes(make):
    mesh = make()
    assert mesh.is_watertight
    rng = np.random.default_rng(7)
    a, b = fans(rng, np.zeros(3), 30, 25, 1.3)
    a[:3] = [[-0.7, 0.5, 0.0]] if make is l_shape else [[0.8, 0.0, 0.0]]  # starting inside
    b[:3] = a[:3] + rng.normal(0, 0.05, (3, 25, 3))
    for thr in (0.002, 0.1):
        stats, fast, ref = assert_same_decision(a, b, [mesh], thr)
        assert np.all(fast[:3, :, 0][ref[:3, :, 0] == 0] == 0)
        assert stats["hit"] > 75 and stats["free"] > 0
    # segments through the concave corner of the L / the hole of the torus miss the solid
    a = np.array([[0.0, 0.0, 0.0]]) if make is l_shape else np.array([[0.0, 0.0, -1.0]])
    b = np.array([[1.0, 1.0, 0.0]]) if make is l_shape else np.array([[0.0, 0.0, 1.0]])
    _, fast, ref = assert_same_decision(a, b, [mesh], 0.05)
    assert ref[0, 0] > 0.05 and fast[0, 0] > 0.05


def test_band_segments_get_the_fcl_distance_to_the_bit():
    mesh = trimesh.creation.icosphere(3, 0.5)
    d = np.linspace(0.099, 0.101, 41)  # around the threshold 0.1, segments above the pole
    a = np.stack([np.zeros_like(d), np.zeros_like(d), 0.5 + d], -1)
    b = a + [1.0, 0.0, 0.0]
    b[:, 2] = a[:, 2]
    stats, fast, ref = assert_same_decision(a, b, [mesh], 0.1, tol=2e-3)
    assert stats["band"] == len(d)
    np.testing.assert_array_equal(fast, ref)


def test_environment_min_distance_decides_with_primitives_and_meshes():
    p = load_problem("tubular-outer")
    env = p.environment
    rng = np.random.default_rng(11)
    a, b = fans(rng, np.array([0.0, 0.0, 0.8]), 20, 30, 2.0)

    class Both:  # the bundled capsules plus two meshes
        capsules, spheres, cylinders, boxes = env.capsules, env.spheres, env.cylinders, env.boxes

        @staticmethod
        def meshes():
            return [trimesh.creation.torus(0.5, 0.1).apply_translation([0, 0, 0.8]), l_shape()]

    thr = 0.05
    fast = environment_min_distance(a, b, Both, decide_below=thr)
    ref = environment_min_distance(a, b, Both)
    np.testing.assert_array_equal(fast < thr, ref < thr)
    assert 0 < np.mean(ref < thr) < 1
    # without meshes the decided distances are the exact ones
    np.testing.assert_array_equal(environment_min_distance(a, b, env, decide_below=thr),
                                  environment_min_distance(a, b, env))


def test_map_with_a_mesh_equals_the_map_from_exact_distances(tmp_path, monkeypatch):
    """End to end: a small outer map with the structure as a mesh, fast decision vs the exact
    per-segment fcl distances in prepare."""
    import yaml

    from maputil import outer_case_data, sub_path
    from rcdpr.mapping import engine
    from rcdpr.model import parse_problem

    structure_mesh(sections=12).export(tmp_path / "structure.stl")
    data, src = outer_case_data({"v1": [-2.1, -1.1, 1.35], "v2": [0.1, 0.6, 2.4], "v3": [-1.35, 1.6],
                                 "v4": [0.35, 1.9, 3.15]})
    data["environment"] = {"objects": [{"type": "mesh", "file": str(tmp_path / "structure.stl")}]}
    p = parse_problem(yaml.safe_load(yaml.safe_dump(data)), source=src)
    path = sub_path(p, 9)
    fast = engine.compute_map(p, path, workers=1)
    calls = []

    def exact(p0, p1, meshes, threshold, **kw):
        calls.append(np.shape(p0))
        return M.segment_mesh_distance(p0, p1, meshes)

    monkeypatch.setattr(M, "segment_mesh_decided", exact)
    ref = engine.compute_map(p, path, workers=1)
    assert len(calls) == len(p.robot.anchors)  # prepare: once per cable, through the patch
    np.testing.assert_array_equal(fast.feasible, ref.feasible)
    np.testing.assert_array_equal(fast.failed, ref.failed)
    assert 0 < fast.feasible.mean() < 1 and np.any(fast.failed & 4)


# ------------------------------------------------------------------------ cache, bad input
def test_index_is_built_once_per_mesh_content():
    m1 = trimesh.creation.icosphere(1, 0.5)
    i1 = M.mesh_index(m1)
    assert M.mesh_index(m1.copy()) is i1
    m2 = m1.copy().apply_translation([1e-3, 0, 0])
    assert M.mesh_index(m2) is not i1


def test_index_cache_is_bounded(monkeypatch):
    monkeypatch.setattr(M, "_cache", type(M._cache)())
    meshes = [trimesh.creation.icosphere(1, 0.5).apply_translation([k, 0, 0]) for k in range(1, 5)]
    first = M.mesh_index(meshes[0])
    monkeypatch.setattr(M, "CACHE_BYTES", 2 * first.nbytes + 1)
    for m in meshes[1:]:
        M.mesh_index(m)
    assert len(M._cache) == 2 and first.digest not in M._cache
    monkeypatch.setattr(M, "CACHE_BYTES", 1)
    last = M.mesh_index(meshes[0])
    assert list(M._cache) == [last.digest]  # the newest always stays


def test_bad_input():
    m = trimesh.creation.icosphere(1, 0.5)
    z3 = np.zeros(3)
    checks = [
        (lambda: M.segment_mesh_decided(z3, z3, [m], 0.0), "threshold"),
        (lambda: M.segment_mesh_decided(z3, z3, [m], np.nan), "threshold"),
        (lambda: M.segment_mesh_decided(z3, z3, [m], 0.1, tol=0.2), "tol"),
        (lambda: M.segment_mesh_decided(z3, z3, ["not a mesh"], 0.1), "meshes[0]"),
        (lambda: M.segment_mesh_decided(np.zeros(2), z3, [m], 0.1), "p0"),
        (lambda: M.mesh_index(trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 5]],
                                              process=False)), "meshes[0].faces"),
        (lambda: M.capsules_mesh([z3], [z3], [0.1]), "capsules"),
    ]
    for fn, field in checks:
        with pytest.raises(ProblemError) as exc:
            fn()
        assert exc.value.field == field, (field, exc.value)


def test_fcl_on_the_patch_is_fcl_on_the_whole_mesh_to_the_bit():
    """:func:`M._fcl_distances` gives fcl only the triangles within the exact distance + tol
    of the segment: the value equals fcl's on the whole mesh's BVH, bit for bit."""
    import fcl

    rng = np.random.default_rng(11)
    meshes = [trimesh.creation.torus(1.0, 0.3, major_sections=48, minor_sections=24),
              trimesh.creation.icosphere(4), l_shape(), structure_mesh(8)]
    for mesh in meshes:
        index = M.mesh_index(mesh)
        bvh = fcl.BVHModel()
        bvh.beginModel(len(index.vertices), len(index.faces))
        bvh.addSubModel(index.vertices, index.faces.astype(np.int32))
        bvh.endModel()
        whole = fcl.CollisionObject(bvh, fcl.Transform())
        lo, hi = mesh.bounds
        a = rng.uniform(lo - 0.3, hi + 0.3, (120, 3))
        b = a + rng.normal(size=(120, 3)) * rng.choice([1e-3, 0.1, 1.0], (120, 1))
        got = M._fcl_distances(index, a, b, index.nearest(a, b))
        for i in range(len(a)):
            seg = b[i] - a[i]
            L = float(np.linalg.norm(seg))
            cap = fcl.CollisionObject(fcl.Capsule(0.0, L),
                                      fcl.Transform(M._rotation_z_to(seg / L), 0.5 * (a[i] + b[i])))
            ref = fcl.distance(whole, cap, fcl.DistanceRequest(), fcl.DistanceResult())
            assert got[i] == max(ref, 0.0) or (ref <= 0 and got[i] == 0.0), (i, got[i], ref)


def test_nearest_is_the_brute_force_minimum():
    rng = np.random.default_rng(12)
    mesh = structure_mesh(8)
    index = M.mesh_index(mesh)
    a = rng.uniform([-2, -3, -0.5], [2, 3, 2.5], (60, 3))
    b = a + rng.normal(size=(60, 3)) * 0.3
    assert_array_equal(index.nearest(a, b), brute_min(a, b, mesh))
