"""Tests of rcdpr.constraints.collision (paper §3.5.2-3.5.3, eq. 7).

Every closed-form distance is compared with dense sampling of both objects; the numba
kernels (Lumelsky's clamping scheme) with the numpy reference (five-candidate minimum); the
box distance with python-fcl on a trimesh box mesh.
"""

import itertools

import numpy as np
import pytest
import trimesh
from hypothesis import example, given, settings, strategies as st
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from rcdpr.constraints import _collision_kernels as kern
from rcdpr.constraints.collision import (cable_cable_distances, cable_cable_min_distance, cable_interference,
                             environment_collision, environment_min_distance, point_segment_distance,
                             segment_box_distance, segment_capsule_distance, segment_cylinder_distance,
                             segment_distance, segment_mesh_distance, segment_sphere_distance,
                             segments_capsules_min_distance)
from rcdpr.errors import ProblemError

coord = st.floats(-2.0, 2.0, allow_nan=False, allow_infinity=False)
point = st.tuples(coord, coord, coord).map(np.array)


@st.composite
def segment_pairs(draw):
    """Random, parallel, collinear, intersecting, degenerate and nearly-parallel pairs."""
    kind = draw(st.sampled_from(["random", "parallel", "collinear", "intersecting", "point", "points",
                                 "near_parallel"]))
    p0, p1, q0, q1 = (draw(point) for _ in range(4))
    d = p1 - p0
    if kind == "parallel":
        q1 = q0 + draw(st.floats(-2, 2)) * d
    elif kind == "collinear":
        q0 = p0 + draw(st.floats(-2, 2)) * d
        q1 = p0 + draw(st.floats(-2, 2)) * d
    elif kind == "intersecting":
        x = p0 + draw(st.floats(0, 1)) * d
        q1 = x + draw(st.floats(0.1, 3)) * (x - q0)
    elif kind == "point":
        p1 = p0.copy()
    elif kind == "points":
        p1, q1 = p0.copy(), q0.copy()
    elif kind == "near_parallel":
        q1 = q0 + d + draw(st.floats(-1e-7, 1e-7)) * draw(point)
    return p0, p1, q0, q1


def sample_segment(p0, p1, n):
    s = np.linspace(0.0, 1.0, n)[:, None]
    return p0 + s * (p1 - p0)


@given(segment_pairs())
@example((np.array([0.0, 0, 1]), np.array([0.0, -1, 0]), np.zeros(3), np.array([0, -1.00000008, -1])))
def test_segment_distance_vs_dense_sampling(pair):
    p0, p1, q0, q1 = pair
    n = 400
    P, Q = sample_segment(p0, p1, n), sample_segment(q0, q1, n)
    sampled = cKDTree(Q).query(P)[0].min()
    exact = segment_distance(p0, p1, q0, q1)
    resolution = (np.linalg.norm(p1 - p0) + np.linalg.norm(q1 - q0)) / (2 * (n - 1))
    assert exact <= sampled + 1e-12
    assert sampled <= exact + resolution + 1e-12
    # refine around the sampled optimum: a local dense sample cannot beat the closed form
    i = np.argmin(cKDTree(Q).query(P)[0])
    s = np.clip(i / (n - 1) + np.linspace(-2, 2, 401) / (n - 1), 0, 1)
    Pf = p0 + s[:, None] * (p1 - p0)
    assert exact <= cKDTree(sample_segment(q0, q1, 20001)).query(Pf)[0].min() + 1e-12


NEAR_PARALLEL = (np.array([0.0, 0, 1]), np.array([0.0, -1, 0]), np.zeros(3), np.array([0, -1.00000008, -1]))


@given(segment_pairs())
@example(NEAR_PARALLEL)
def test_numba_segment_distance_matches_numpy(pair):
    p0, p1, q0, q1 = pair
    ref = segment_distance(p0, p1, q0, q1)
    got = kern.seg_seg_dist(*p0, *p1, *q0, *q1)
    assert abs(got - ref) <= 1e-9 * (1 + np.abs(np.concatenate(pair)).max())
    assert abs(segment_distance(q1, q0, p1, p0) - ref) <= 1e-12 * (1 + ref)  # symmetry


@given(segment_pairs(), st.integers(0, 2 ** 32 - 1))
def test_segment_distance_rigid_invariance(pair, seed):
    rng = np.random.default_rng(seed)
    R = Rotation.random(random_state=rng).as_matrix()
    t = rng.uniform(-100, 100, 3)
    moved = [R @ p + t for p in pair]
    assert abs(segment_distance(*moved) - segment_distance(*pair)) < 1e-10


def test_segment_distance_known_cases():
    z = np.zeros(3)
    x, y = np.eye(3)[0], np.eye(3)[1]
    assert segment_distance(z, x, z + y, x + y) == pytest.approx(1.0)  # parallel
    assert segment_distance(z, x, 2 * x + y, 3 * x + y) == pytest.approx(np.sqrt(2))  # parallel, disjoint
    assert segment_distance(z, x, 0.5 * x - y, 0.5 * x + y) == pytest.approx(0.0)  # crossing
    assert segment_distance(z, z, x, x) == pytest.approx(1.0)  # two points
    assert point_segment_distance(y, z, x) == pytest.approx(1.0)
    assert point_segment_distance(2 * x, z, z) == pytest.approx(2.0)
    d = segment_distance(np.zeros((4, 5, 3)), np.ones(3), np.full(3, 2.0), np.full(3, 3.0))
    assert d.shape == (4, 5)


# --- cable-cable ------------------------------------------------------------------------------
LS = 7.0
ANCHORS = np.array([[-0.135, -0.1, -0.125], [-0.1, -0.135, 0.125], [-0.135, 0.1, -0.125], [-0.1, 0.135, 0.125],
                    [0.135, 0.1, -0.125], [0.1, 0.135, 0.125], [0.135, -0.1, -0.125], [0.1, -0.135, 0.125]])
V13 = [-2.10, -1.85, -1.60, -1.35, -1.10, 1.10, 1.35, 1.60, 1.85, 2.10]
V24 = [0.10, 0.35, 0.60, 0.85, 1.10, 1.90, 2.15, 2.40, 2.65, 2.90, 3.15, 3.40]


def paper_cables(n, seed):
    """Exit points (eqs. 33-40) and platform points for random poses of the outer case."""
    rng = np.random.default_rng(seed)
    v1, v2, v3, v4 = rng.choice(V13, n), rng.choice(V24, n), rng.choice(V13, n), rng.choice(V24, n)
    h = np.full(n, LS / 2)
    A = np.stack([np.stack(c, -1) for c in [(v1, -h, v4), (v1, -h, v2), (v1, h, v4), (v1, h, v2),
                                            (v3, h, v4), (v3, h, v2), (v3, -h, v4), (v3, -h, v2)]], 1)
    t = rng.uniform([-1.5, -2.5, 0.3], [1.5, 2.5, 3.0], (n, 3))
    R = Rotation.from_rotvec(rng.normal(size=(n, 3)) * 0.3).as_matrix()
    B = t[:, None] + np.einsum("nij,mj->nmi", R, ANCHORS)
    return A, B


def test_cable_cable_matrix_vs_pairwise_loop():
    A, B = paper_cables(30, 0)
    D = cable_cable_distances(A, B)
    assert D.shape == (30, 8, 8)
    for n in range(30):
        for i, j in itertools.combinations(range(8), 2):
            assert D[n, i, j] == pytest.approx(segment_distance(A[n, i], B[n, i], A[n, j], B[n, j]), abs=1e-14)
            assert D[n, i, j] == D[n, j, i]
        assert np.all(np.isinf(np.diag(D[n])))


@pytest.mark.parametrize("parallel", [True, False])
def test_cable_cable_min_numba_matches_numpy(parallel):
    A, B = paper_cables(2000, 1)
    # a few crossing / parallel / shared-platform-point cases
    B[0, 1] = B[0, 0]
    A[1, 3] = A[1, 2] + (B[1, 3] - B[1, 2])
    ref = cable_cable_min_distance(A, B, backend="numpy")
    got = cable_cable_min_distance(A, B, parallel=parallel)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)
    assert ref[0] == 0.0
    assert got.shape == (2000,)
    one = cable_cable_min_distance(A[5], B[5])
    assert one.shape == () and one == pytest.approx(ref[5], abs=1e-14)


def test_cable_interference_eq7():
    d = np.array([0.0, 0.0039, 0.004, 0.1])
    np.testing.assert_array_equal(cable_interference(d, 0.004), [True, True, False, False])
    np.testing.assert_array_equal(environment_collision(d, 0.004), [True, False, False, False])
    np.testing.assert_array_equal(environment_collision([0.00199, 0.002], 0.004), [True, False])


# --- cable-environment -------------------------------------------------------------------------
def fibonacci_sphere(n):
    i = np.arange(n) + 0.5
    phi = np.arccos(1 - 2 * i / n)
    theta = np.pi * (1 + 5 ** 0.5) * i
    return np.stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)], -1)


def sampled_distance(p0, p1, surface, inside, spacing, n=2000):
    """Dense sampling: 0 if a segment sample is inside the solid, else nearest surface sample."""
    P = sample_segment(p0, p1, n)
    if np.any(inside(P)):
        return 0.0, 0.0
    res = np.linalg.norm(p1 - p0) / (2 * (n - 1)) + spacing
    return cKDTree(surface).query(P)[0].min(), res


@given(point, point, point, st.floats(0.05, 1.0))
def test_sphere_distance_vs_sampling(p0, p1, c, radius):
    n = 20000
    surface = c + radius * fibonacci_sphere(n)
    spacing = radius * np.sqrt(4 * np.pi / n)
    sampled, res = sampled_distance(p0, p1, surface, lambda P: np.linalg.norm(P - c, axis=-1) <= radius, spacing)
    exact = segment_sphere_distance(p0, p1, c[None], [radius])[0]
    assert exact <= sampled + 1e-12
    assert sampled <= exact + res + 1e-12


@settings(max_examples=30)
@given(point, point, point, point, st.floats(0.0, 0.5))
def test_capsule_distance_vs_sampling(p0, p1, c0, c1, radius):
    axis = sample_segment(c0, c1, 300)
    dirs = fibonacci_sphere(300)
    surface = (axis[:, None] + radius * dirs[None]).reshape(-1, 3)
    spacing = np.linalg.norm(c1 - c0) / 299 + radius * np.sqrt(4 * np.pi / 300)
    sampled, res = sampled_distance(
        p0, p1, surface, lambda P: point_segment_distance(P, c0, c1) <= radius, spacing)
    exact = segment_capsule_distance(p0, p1, c0[None], c1[None], [radius])[0]
    assert exact <= sampled + 1e-9
    assert sampled <= exact + res + 1e-12


def cylinder_surface(c0, c1, radius, n_ang=240, n_h=120, n_r=40):
    axis = c1 - c0
    H = np.linalg.norm(axis)
    a = axis / H
    e1 = np.cross(a, [1.0, 0, 0] if abs(a[0]) < 0.9 else [0, 1.0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a, e1)
    ang = np.linspace(0, 2 * np.pi, n_ang, endpoint=False)
    ring = np.cos(ang)[:, None] * e1 + np.sin(ang)[:, None] * e2
    h = np.linspace(0, 1, n_h)
    lateral = (c0 + h[:, None, None] * axis + radius * ring[None]).reshape(-1, 3)
    rr = np.linspace(0, 1, n_r)
    disc = (rr[:, None, None] * radius * ring[None]).reshape(-1, 3)
    spacing = max(2 * np.pi * radius / n_ang, H / (n_h - 1), radius / (n_r - 1))
    return np.vstack([lateral, c0 + disc, c1 + disc]), spacing


@settings(max_examples=30)
@given(point, point, point, point, st.floats(0.05, 1.0))
def test_cylinder_distance_vs_sampling(p0, p1, c0, c1, radius):
    if np.linalg.norm(c1 - c0) < 0.05:
        c1 = c0 + np.array([0.0, 0.0, 0.5])
    surface, spacing = cylinder_surface(c0, c1, radius)
    a = (c1 - c0) / np.linalg.norm(c1 - c0)

    def inside(P):
        h = (P - c0) @ a
        rho = np.linalg.norm(P - c0 - h[:, None] * a, axis=-1)
        return (h >= 0) & (h <= np.linalg.norm(c1 - c0)) & (rho <= radius)

    sampled, res = sampled_distance(p0, p1, surface, inside, spacing)
    exact = segment_cylinder_distance(p0, p1, c0[None], c1[None], [radius])[0]
    assert exact <= sampled + 1e-9
    assert sampled <= exact + res + 1e-12


def box_surface(c, R, h, n=60):
    g = np.linspace(-1, 1, n)
    u, v = np.meshgrid(g, g)
    pts = []
    for ax in range(3):
        for sgn in (-1.0, 1.0):
            f = np.zeros((n * n, 3))
            f[:, ax] = sgn
            f[:, (ax + 1) % 3] = u.ravel()
            f[:, (ax + 2) % 3] = v.ravel()
            pts.append(f)
    local = np.vstack(pts) * h
    return c + local @ R.T, 2 * h.max() / (n - 1)


@given(point, point, point, st.integers(0, 2 ** 32 - 1),
       st.tuples(st.floats(0.05, 1), st.floats(0.05, 1), st.floats(0.05, 1)).map(np.array))
def test_box_distance_vs_sampling(p0, p1, c, seed, h):
    R = Rotation.random(random_state=seed).as_matrix()
    surface, spacing = box_surface(c, R, h)
    sampled, res = sampled_distance(
        p0, p1, surface, lambda P: np.all(np.abs((P - c) @ R) <= h, axis=-1), spacing)
    exact = segment_box_distance(p0, p1, c[None], R[None], h[None])[0]
    assert exact <= sampled + 1e-9
    assert sampled <= exact + res + 1e-12


def test_box_distance_axis_aligned_parallel_and_degenerate():
    c, R, h = np.zeros((1, 3)), np.eye(3)[None], np.array([[1.0, 1.0, 1.0]])
    cases = [  # (p0, p1, expected)
        ([2, -5, 0], [2, 5, 0], 1.0),  # parallel to a face, overlapping it
        ([2, 2, 0], [2, 5, 0], np.sqrt(2)),  # parallel, beyond an edge
        ([3, 0, 3], [3, 0, 3], np.sqrt(8)),  # a point
        ([0, 0, 0], [0.1, 0, 0], 0.0),  # inside
        ([-5, 0.5, 0.5], [5, 0.5, 0.5], 0.0),  # through
        ([1, 1, 1], [2, 2, 2], 0.0),  # touching a vertex
        ([2, 0, 3], [0, 2, 3], None),  # skew above the top face (reference: fcl)
    ]
    for p0, p1, expected in cases[:-1]:
        assert segment_box_distance(p0, p1, c, R, h)[0] == pytest.approx(expected, abs=1e-14)
    # skew edge case against fcl
    mesh = trimesh.creation.box(extents=[2, 2, 2])
    p0, p1, _ = cases[-1]
    assert segment_box_distance(p0, p1, c, R, h)[0] == pytest.approx(
        segment_mesh_distance(p0, p1, [mesh])[0], abs=1e-9)


def test_mesh_distance_vs_analytic_box():
    rng = np.random.default_rng(12)
    c, h = np.array([0.3, -0.2, 1.0]), np.array([0.4, 0.7, 0.5])
    R = Rotation.from_rotvec([0.4, -0.3, 0.9]).as_matrix()
    mesh = trimesh.creation.box(extents=2 * h)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, c
    mesh.apply_transform(T)
    p0 = c + rng.uniform(-2, 2, (150, 3))
    p1 = c + rng.uniform(-2, 2, (150, 3))
    p1[:5] = p0[:5]  # points
    p0[5], p1[5] = c + 0.1, c - 0.1  # fully inside: 0 through the winding number
    ref = segment_box_distance(p0, p1, c[None], R[None], h[None])[:, 0]
    got = segment_mesh_distance(p0, p1, [mesh])[:, 0]
    np.testing.assert_allclose(got, ref, atol=1e-7)
    assert got[5] == 0.0 and (ref == 0).sum() > 10 and (ref > 0).sum() > 10


@given(point, point, st.integers(0, 2 ** 32 - 1))
def test_environment_distances_rigid_invariance(p0, p1, seed):
    rng = np.random.default_rng(seed)
    Rg = Rotation.random(random_state=rng).as_matrix()
    tg = rng.uniform(-50, 50, 3)

    def move(x):
        return x @ Rg.T + tg

    c0, c1 = rng.uniform(-2, 2, (3, 3)), rng.uniform(-2, 2, (3, 3))
    rad = rng.uniform(0.05, 0.5, 3)
    Rb = Rotation.random(3, random_state=rng).as_matrix()
    hb = rng.uniform(0.1, 1, (3, 3))
    before = [segment_sphere_distance(p0, p1, c0, rad), segment_capsule_distance(p0, p1, c0, c1, rad),
              segment_cylinder_distance(p0, p1, c0, c1, rad), segment_box_distance(p0, p1, c0, Rb, hb)]
    after = [segment_sphere_distance(move(p0), move(p1), move(c0), rad),
             segment_capsule_distance(move(p0), move(p1), move(c0), move(c1), rad),
             segment_cylinder_distance(move(p0), move(p1), move(c0), move(c1), rad),
             segment_box_distance(move(p0), move(p1), move(c0), Rg @ Rb, hb)]
    for b, a in zip(before, after):
        np.testing.assert_allclose(a, b, atol=1e-9)


@pytest.mark.parametrize("parallel", [True, False])
def test_capsules_min_numba_matches_numpy(parallel):
    rng = np.random.default_rng(13)
    p0, p1 = rng.uniform(-3, 3, (500, 8, 3)), rng.uniform(-3, 3, (500, 8, 3))
    c0, c1, r = rng.uniform(-3, 3, (20, 3)), rng.uniform(-3, 3, (20, 3)), rng.uniform(0, 0.3, 20)
    c1[0] = c0[0]  # a sphere-like capsule
    ref = segments_capsules_min_distance(p0, p1, c0, c1, r, backend="numpy")
    got = segments_capsules_min_distance(p0, p1, c0, c1, r, parallel=parallel)
    assert got.shape == (500, 8)
    np.testing.assert_allclose(got, ref, atol=1e-12)
    np.testing.assert_allclose(ref, segment_capsule_distance(p0, p1, c0, c1, r).min(-1), atol=0)


class StubEnvironment:
    def __init__(self, rng, empty=False):
        n = 0 if empty else 2
        self._caps = (rng.uniform(-2, 2, (n, 3)), rng.uniform(-2, 2, (n, 3)), rng.uniform(0, 0.2, n))
        self._sph = (rng.uniform(-2, 2, (n, 3)), rng.uniform(0.05, 0.2, n))
        self._cyl = (rng.uniform(-2, 2, (n, 3)), rng.uniform(-2, 2, (n, 3)), rng.uniform(0.05, 0.2, n))
        self._box = (rng.uniform(-2, 2, (n, 3)), Rotation.random(n, random_state=rng).as_matrix().reshape(n, 3, 3),
                     rng.uniform(0.05, 0.3, (n, 3)))
        self._meshes = [] if empty else [trimesh.creation.icosphere(1, radius=0.3).apply_translation([1.5, 1.5, 1.5])]

    def capsules(self):
        return self._caps

    def spheres(self):
        return self._sph

    def cylinders(self):
        return self._cyl

    def boxes(self):
        return self._box

    def meshes(self):
        return self._meshes


def test_environment_min_distance_with_stub():
    rng = np.random.default_rng(14)
    env = StubEnvironment(rng)
    p0, p1 = rng.uniform(-3, 3, (10, 8, 3)), rng.uniform(-3, 3, (10, 8, 3))
    d = environment_min_distance(p0, p1, env)
    ref = np.min(np.concatenate([
        segment_capsule_distance(p0, p1, *env.capsules()), segment_sphere_distance(p0, p1, *env.spheres()),
        segment_cylinder_distance(p0, p1, *env.cylinders()), segment_box_distance(p0, p1, *env.boxes()),
        segment_mesh_distance(p0, p1, env.meshes())], -1), -1)
    assert d.shape == (10, 8)
    np.testing.assert_allclose(d, ref, atol=1e-12)
    assert np.any(d == 0) and np.any(d > 0)
    empty = environment_min_distance(p0, p1, StubEnvironment(rng, empty=True))
    assert np.all(np.isinf(empty))


# --- bad input ---------------------------------------------------------------------------------
def test_bad_input():
    z3 = np.zeros(3)
    o = np.ones((1, 3))
    checks = [
        (lambda: segment_distance(np.zeros(2), z3, z3, z3), "p0"),
        (lambda: segment_distance(z3, z3, z3, [np.nan, 0, 0]), "q1"),
        (lambda: segment_distance(np.zeros((2, 3)), np.zeros((3, 3)), z3, z3), "p1"),
        (lambda: point_segment_distance(np.zeros(4), z3, z3), "x"),
        (lambda: cable_cable_distances(np.zeros((1, 3)), np.zeros((1, 3))), "exit_points"),
        (lambda: cable_cable_min_distance(np.zeros(3), np.zeros(3)), "exit_points"),
        (lambda: cable_cable_min_distance(np.zeros((2, 8, 3)), np.zeros((3, 8, 3))), "platform_points"),
        (lambda: cable_cable_min_distance(np.zeros((8, 3)), np.zeros((8, 3)), backend="gpu"), "backend"),
        (lambda: cable_interference([1.0], 0.0), "robot.cable_diameter"),
        (lambda: environment_collision([1.0], np.nan), "robot.cable_diameter"),
        (lambda: environment_collision([1.0], "thick"), "robot.cable_diameter"),
        (lambda: cable_interference([1.0], None), "robot.cable_diameter"),
        (lambda: segment_sphere_distance(z3, z3, o, [-1.0]), "spheres.radius"),
        (lambda: segment_sphere_distance(z3, z3, o, [1.0, 2.0]), "spheres.radius"),
        (lambda: segment_sphere_distance(z3, z3, np.zeros((1, 2)), [1.0]), "spheres.center"),
        (lambda: segment_capsule_distance(z3, z3, o, o, [np.inf]), "capsules.radius"),
        (lambda: segments_capsules_min_distance(z3, z3, o, o, [1.0], backend="x"), "backend"),
        (lambda: segments_capsules_min_distance(z3, z3, o, o, [-1.0]), "capsules.radius"),
        (lambda: segment_cylinder_distance(z3, z3, o, o, [1.0]), "cylinders.p1"),
        (lambda: segment_box_distance(z3, z3, o, np.eye(3)[None] * 2, o), "boxes.rotation"),
        (lambda: segment_box_distance(z3, z3, o, np.eye(3)[None], -o), "boxes.half_extents"),
        (lambda: segment_box_distance(z3, z3, o, np.eye(3), o), "boxes.rotation"),
        (lambda: segment_mesh_distance(z3, z3, ["not a mesh"]), "meshes[0]"),
        (lambda: environment_min_distance(z3, z3, object()), "environment"),
    ]
    for fn, field in checks:
        with pytest.raises(ProblemError) as exc:
            fn()
        assert exc.value.field == field, (field, exc.value)


def test_environment_min_distance_with_bundled_environment():
    """The real rcdpr.model.Environment satisfies the duck-typed interface."""
    from rcdpr.model import load_problem

    env = load_problem("tubular-outer").environment
    A, B = paper_cables(40, 15)
    c0, c1, r = env.capsules()
    assert len(c0) > 0
    d = environment_min_distance(A, B, env)
    assert d.shape == (40, 8)
    # independent check: dense sampling of the cables against the capsule axes
    P = A[..., None, :] + np.linspace(0, 1, 2001)[:, None] * (B - A)[..., None, :]  # (40, 8, 2001, 3)
    axes = np.concatenate([sample_segment(a, b, 400) for a, b in zip(c0, c1)])
    rad = np.repeat(r, 400)
    tree = cKDTree(axes)
    dist, idx = tree.query(P.reshape(-1, 3))
    sampled = np.maximum(dist - rad[idx], 0).reshape(40, 8, 2001).min(-1)
    res = np.linalg.norm(B - A, axis=-1) / 4000 + np.max(np.linalg.norm(c1 - c0, axis=-1)) / 399 + r.max()
    assert np.all(d <= sampled + 1e-12)
    assert np.all(sampled <= d + res)
