"""Tests of rcdpr.path (paper §3.4): Chinese postman against brute force, Euler trails
(Fleury vs networkx), discretization, bad input, bundled tubular paths, CLI."""

from __future__ import annotations

import itertools
import json
import pathlib

import networkx as nx
import numpy as np
import pytest
import yaml

from rcdpr.errors import PathError
from rcdpr.path import (PathSpec, build_path, fleury, is_euler_trail, load_path_spec,
                        networkx_trail, postman_augmentations)
from rcdpr.path.route import _Graph

CASES = pathlib.Path(__file__).resolve().parents[1] / "src" / "rcdpr" / "cases"


def spec(via, segs, **kw):
    kw.setdefault("n_points", 200)
    return PathSpec.parse(dict(via_points=via, segments=segs, **kw))


def random_graph(seed, n_v=5, n_e=7):
    """Connected random graph with random 3-D coordinates (weights = Euclidean lengths)."""
    rng = np.random.default_rng(seed)
    while True:
        via = {f"v{k}": rng.uniform(0, 3, 3).round(3).tolist() for k in range(n_v)}
        pairs = list(itertools.combinations(range(n_v), 2))
        chosen = rng.choice(len(pairs), size=n_e, replace=False)
        segs = [[f"v{pairs[c][0]}", f"v{pairs[c][1]}"] for c in sorted(chosen)]
        g = nx.Graph([tuple(s) for s in segs])
        if g.number_of_nodes() == n_v and nx.is_connected(g):
            return via, segs


def brute_force_postman(via, segs, closed, straight=False, bound=2):
    """Minimal route length by enumerating duplications (repeat) or added straight edges."""
    xyz = {k: np.array(v) for k, v in via.items()}
    w = [np.linalg.norm(xyz[a] - xyz[b]) for a, b in segs]
    base = sum(w)
    names = list(via)
    deg0 = {n: 0 for n in names}
    for a, b in segs:
        deg0[a] += 1
        deg0[b] += 1
    if straight:
        cand = list(itertools.combinations(names, 2))
        cw = [np.linalg.norm(xyz[a] - xyz[b]) for a, b in cand]
        mults = itertools.product(range(2), repeat=len(cand))
    else:
        cand, cw = segs, w
        mults = itertools.product(range(bound + 1), repeat=len(segs))
    best = np.inf
    for m in mults:
        deg = dict(deg0)
        for k, c in enumerate(m):
            if c:
                deg[cand[k][0]] += c
                deg[cand[k][1]] += c
        n_odd = sum(d % 2 for d in deg.values())
        if n_odd == 0 or (not closed and n_odd == 2):
            best = min(best, base + sum(c * x for c, x in zip(m, cw)))
    return best


# ------------------------------------------------------------------ postman optimality
@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("closed", [True, False])
def test_postman_matches_brute_force_repeat(seed, closed):
    via, segs = random_graph(seed, n_v=5, n_e=6 + seed % 3)
    p = build_path(spec(via, segs, closed=closed))
    assert p.length == pytest.approx(brute_force_postman(via, segs, closed), rel=1e-9)
    # the closed-None choice is the shorter one
    q = build_path(spec(via, segs, closed=None))
    assert q.length == pytest.approx(min(brute_force_postman(via, segs, True),
                                         brute_force_postman(via, segs, False)), rel=1e-9)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("closed", [True, False])
def test_postman_matches_brute_force_straight(seed, closed):
    via, segs = random_graph(100 + seed, n_v=5, n_e=6)
    p = build_path(spec(via, segs, closed=closed, supplementary="straight"))
    assert p.length == pytest.approx(brute_force_postman(via, segs, closed, straight=True), rel=1e-9)
    assert p.length <= build_path(spec(via, segs, closed=closed)).length + 1e-9


@pytest.mark.parametrize("seed", range(6))
def test_open_path_with_start_matches_brute_force(seed):
    via, segs = random_graph(200 + seed, n_v=5, n_e=7)
    xyz = {k: np.array(v) for k, v in via.items()}
    w = {tuple(s): np.linalg.norm(xyz[s[0]] - xyz[s[1]]) for s in segs}
    best = np.inf
    for m in itertools.product(range(3), repeat=len(segs)):
        g = nx.MultiGraph()
        for (s, c) in zip(segs, m):
            for _ in range(1 + c):
                g.add_edge(*s)
        odd = [v for v in g if g.degree(v) % 2]
        if not odd or (len(odd) == 2 and "v0" in odd):
            best = min(best, sum((1 + c) * w[tuple(s)] for s, c in zip(segs, m)))
    p = build_path(spec(via, segs, closed=False, start="v0"))
    assert p.route[0] == "v0"
    assert p.length == pytest.approx(best, rel=1e-9)


# ------------------------------------------------------------------ traversal counts
@pytest.mark.parametrize("seed", range(8))
def test_every_segment_traversed_as_the_route_says(seed):
    via, segs = random_graph(300 + seed, n_v=6, n_e=9)
    p = build_path(spec(via, segs, closed=bool(seed % 2)))
    legs = [frozenset(x) for x in zip(p.route[:-1], p.route[1:])]
    expected = {frozenset(s): 1 for s in segs}
    for a, b in p.supplementary:
        expected[frozenset((a, b))] = expected.get(frozenset((a, b)), 0) + 1
    counts = {k: legs.count(k) for k in set(legs)}
    assert counts == expected
    assert (p.route[0] == p.route[-1]) == p.closed
    # total length = segments + supplementary = polyline length of the discretized path
    xyz = {k: np.array(v) for k, v in via.items()}
    supp = sum(np.linalg.norm(xyz[a] - xyz[b]) for a, b in p.supplementary)
    assert p.length == pytest.approx(p.covered_length + supp, rel=1e-12)
    assert np.linalg.norm(np.diff(p.positions, axis=0), axis=1).sum() == pytest.approx(p.length)


def test_already_eulerian_graph_gets_no_supplementary():
    via = {"a": [0, 0, 0], "b": [1, 0, 0], "c": [1, 1, 0], "d": [0, 1, 0]}
    segs = [["a", "b"], ["b", "c"], ["c", "d"], ["d", "a"]]
    for closed in (True, None):
        p = build_path(spec(via, segs, closed=closed))
        assert p.supplementary == [] and p.closed and p.length == pytest.approx(4.0)
    # a path graph is semi-Eulerian: open path without supplementary segments
    p = build_path(spec(via, segs[:3], closed=False))
    assert p.supplementary == [] and not p.closed and p.length == pytest.approx(3.0)
    assert {p.route[0], p.route[-1]} == {"a", "d"}


def test_fig5_like_example():
    """Square with a centre node joined to the corners (8 segments, 4 odd corners, paper Fig. 5)."""
    via = {"N1": [0, 0, 0], "N2": [2, 0, 0], "N3": [2, 2, 0], "N4": [0, 2, 0], "N5": [1, 1, 0]}
    segs = [["N1", "N2"], ["N2", "N3"], ["N3", "N4"], ["N4", "N1"],
            ["N1", "N5"], ["N2", "N5"], ["N3", "N5"], ["N4", "N5"]]
    p = build_path(spec(via, segs, closed=True, start="N1"))
    assert p.length == pytest.approx(8 + 4 * np.sqrt(2) + 4)   # two sides repeated
    assert len(p.supplementary) == 2 and p.route[0] == p.route[-1] == "N1"
    # route options: the two matchings {N1N2, N3N4} / {N1N4, N2N3}, each with its trails
    assert p.route_options is not None and p.route_options > 2
    routes = {tuple(build_path(spec(via, segs, closed=True, start="N1"), route=k).route)
              for k in range(p.route_options)}
    assert len(routes) == p.route_options
    with pytest.raises(PathError, match="route"):
        build_path(spec(via, segs, closed=True, start="N1"), route=p.route_options)


# ------------------------------------------------------------------ Fleury vs networkx
@pytest.mark.parametrize("seed", range(10))
def test_fleury_and_networkx_both_valid_same_length(seed):
    via, segs = random_graph(400 + seed, n_v=6, n_e=10)
    s = spec(via, segs, closed=bool(seed % 2))
    g = _Graph(s)
    closed, length, augs = postman_augmentations(s, g)
    for aug in augs:
        start = aug.ends[0] if aug.ends else 0
        t_f = fleury(aug.counts, start, g.n)
        t_n = networkx_trail(aug.counts, start, g.n)
        assert is_euler_trail(t_f, aug.counts) and is_euler_trail(t_n, aug.counts)
        lf = sum(g.length(a, b) for a, b in zip(t_f[:-1], t_f[1:]))
        ln = sum(g.length(a, b) for a, b in zip(t_n[:-1], t_n[1:]))
        assert lf == pytest.approx(length) and ln == pytest.approx(length)
        assert (t_f[0] == t_f[-1]) == (aug.ends is None) == (t_n[0] == t_n[-1])
    # route 0 is Fleury's trail on the first augmentation
    p = build_path(s)
    first = augs[0]
    start = sorted(first.ends)[0] if first.ends else 0
    assert p.route == [g.names[v] for v in fleury(first.counts, start, g.n)]


def test_route_options_count_against_networkx_enumeration():
    """Trails of a small Eulerian multigraph: count by brute force over edge permutations."""
    via = {"a": [0, 0, 0], "b": [1, 0, 0], "c": [1, 1, 0], "d": [2, 1, 0], "e": [1.5, 2, 0]}
    segs = [["a", "b"], ["b", "c"], ["c", "a"], ["c", "d"], ["d", "e"], ["e", "c"]]
    p = build_path(spec(via, segs, closed=True, start="a"))
    seqs = set()
    for perm in itertools.permutations(range(len(segs))):
        cur, seq, ok = "a", ["a"], True
        for k in perm:
            x, y = segs[k]
            if cur == x:
                cur = y
            elif cur == y:
                cur = x
            else:
                ok = False
                break
            seq.append(cur)
        if ok and cur == "a":
            seqs.add(tuple(seq))
    assert len(seqs) == 4 and p.supplementary == []
    assert p.route_options == len(seqs)
    assert {tuple(build_path(spec(via, segs, closed=True, start="a"), route=k).route)
            for k in range(len(seqs))} == seqs


# ------------------------------------------------------------------ discretization
@pytest.mark.parametrize("seed", range(5))
def test_discretization_keeps_every_via_visit(seed):
    via, segs = random_graph(500 + seed, n_v=6, n_e=9)
    s = spec(via, segs, closed=None, n_points=60 + 17 * seed)
    p = build_path(s)
    assert p.n_points == s.n_points
    vi = np.flatnonzero(p.is_via)
    assert len(vi) == len(p.route)
    for k, i in enumerate(vi):
        assert np.array_equal(p.positions[i], np.array(via[p.route[k]], float))
    assert sorted(i for idx in p.via_indices.values() for i in idx) == vi.tolist()
    for name, idx in p.via_indices.items():
        assert all(p.route[list(vi).index(i)] == name for i in idx)
    # no duplicated consecutive points
    assert np.all(np.linalg.norm(np.diff(p.positions, axis=0), axis=1) > 1e-9)
    # D'Hondt split of the intervals: moving one interval from any leg to the leg with the
    # largest spacing cannot lower the largest spacing
    q = np.bincount(p.leg[:-1], minlength=len(p.route) - 1)
    ell = np.array([np.linalg.norm(np.array(via[a]) - np.array(via[b]))
                    for a, b in zip(p.route[:-1], p.route[1:])])
    assert q.sum() == p.n_points - 1 and np.all(q >= 1)
    s_max = (ell / q).max()
    assert np.all(ell[q > 1] / (q[q > 1] - 1) >= s_max - 1e-12)
    steps = np.linalg.norm(np.diff(p.positions, axis=0), axis=1)
    assert steps.max() == pytest.approx(s_max)


def test_spacing_mode_and_segment_ids():
    via = {"a": [0, 0, 0], "b": [1, 0, 0], "c": [1, 0.35, 0]}
    p = build_path(spec(via, [["a", "b"], ["b", "c"]], n_points=None, spacing=0.1))
    steps = np.linalg.norm(np.diff(p.positions, axis=0), axis=1)
    assert steps.max() <= 0.1 + 1e-12
    assert p.n_points == 10 + 4 + 1
    assert p.segment.tolist() == [0] * 10 + [1] * 5
    assert p.via_indices == {"a": [0], "b": [10], "c": [14]}


def test_revisit_is_represented_by_repeated_via_index():
    # star: centre visited several times, once per pass
    via = {"o": [0, 0, 0], "a": [1, 0, 0], "b": [0, 1, 0], "c": [-1, 0, 0]}
    p = build_path(spec(via, [["o", "a"], ["o", "b"], ["o", "c"]], closed=True, start="o",
                        n_points=50))
    assert p.route == ["o", "a", "o", "b", "o", "c", "o"]
    assert len(p.via_indices["o"]) == 4 and p.via_indices["o"][0] == 0
    assert p.via_indices["o"][-1] == 49
    assert p.leg_supplementary.tolist() == [False, True, False, True, False, True]


def test_orientation_override_per_segment():
    via = {"a": [0, 0, 0], "b": [1, 0, 0], "c": [1, 1, 0]}
    R0 = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])
    s = spec(via, [["a", "b"], ["b", "c"]], n_points=11,
             orientations=[{"segment": ["c", "b"], "rpy": [0.0, 0.0, np.pi]}])
    p = build_path(s, rotation=R0)
    on = p.segment == 1
    assert np.allclose(p.rotations[~on], R0)
    assert np.allclose(p.rotations[on], np.diag([-1.0, -1.0, 1.0]), atol=1e-12)
    q = p.quaternions()
    assert np.allclose(np.abs(q[on][:, 2]), 1.0)


# ------------------------------------------------------------------ bad input
VIA = {"a": [0, 0, 0], "b": [1, 0, 0], "c": [1, 1, 0]}


@pytest.mark.parametrize("data, field, msg", [
    (dict(segments=[["a", "x"]]), "path.segments[0]", "unknown via point"),
    (dict(segments=[["a", "a"]]), "path.segments[0]", "zero-length"),
    (dict(segments=[["a", "b"], ["b", "a"]]), "path.segments[1]", "duplicate"),
    (dict(segments=[]), "path.segments", "at least one"),
    (dict(via_points={**VIA, "d": [5, 5, 5], "e": [6, 5, 5]},
          segments=[["a", "b"], ["b", "c"], ["d", "e"]]), "path.segments", "not connected"),
    (dict(via_points={**VIA, "d": [1, 1, 0]}, segments=[["a", "b"], ["c", "d"], ["b", "c"]]),
     "path.via_points.d", "coincides"),
    (dict(via_points={**VIA, "d": [2, 2, 2]}), "path.via_points.d", "not an end"),
    (dict(via_points={"a": [0, 0, float("nan")], "b": [1, 0, 0], "c": [1, 1, 0]}),
     "path.via_points.a", "finite"),
    (dict(via_points={"a": [0, 0, float("inf")], "b": [1, 0, 0], "c": [1, 1, 0]}),
     "path.via_points.a", "finite"),
    (dict(via_points={"a": [0, 0], "b": [1, 0, 0], "c": [1, 1, 0]}), "path.via_points.a[2]",
     "required"),
    (dict(start="z"), "path.start", "not a via point"),
    (dict(n_points=None), "path.n_points", "exactly one"),
    (dict(spacing=0.1), "path.n_points", "exactly one"),
    (dict(n_points=None, spacing=-1.0), "path.spacing", "> 0"),
    (dict(n_points=None, spacing=float("nan")), "path.spacing", "> 0"),
    (dict(n_points=1), "path.n_points", ">= 2"),
    (dict(route=-1), "path.route", "greater than or equal"),
    (dict(supplementary="curvy"), "path.supplementary", "repeat"),
    (dict(extra_key=1), "path.extra_key", "Extra"),
    (dict(orientations=[{"segment": ["a", "c"], "rpy": [0, 0, 0]}]),
     "path.orientations[0].segment", "not one of the segments"),
    (dict(orientations=[{"segment": ["a", "b"], "rpy": [0, float("nan"), 0]}]),
     "path.orientations[0].rpy", "finite"),
])
def test_bad_input_raises_path_error(data, field, msg):
    base = dict(via_points=VIA, segments=[["a", "b"], ["b", "c"]], n_points=10)
    base.update(data)
    with pytest.raises(PathError, match=msg) as info:
        PathSpec.parse(base)
    assert info.value.field == field


def test_too_few_points_for_the_via_visits():
    s = spec(VIA, [["a", "b"], ["b", "c"], ["c", "a"]], closed=True, n_points=3)
    with pytest.raises(PathError, match="via-point visits") as info:
        build_path(s)
    assert info.value.field == "n_points"
    assert build_path(spec(VIA, [["a", "b"], ["b", "c"], ["c", "a"]], closed=True,
                           n_points=4)).n_points == 4


@pytest.mark.parametrize("rotation, msg", [(np.eye(2), "shape"), (np.full((3, 3), np.nan), "finite"),
                                           (2 * np.eye(3), "rotation matrix"),
                                           (np.diag([1, 1, -1.0]), "rotation matrix")])
def test_bad_rotation(rotation, msg):
    with pytest.raises(PathError, match=msg):
        build_path(spec(VIA, [["a", "b"], ["b", "c"]]), rotation=rotation)


def test_bad_route_argument():
    with pytest.raises(PathError, match="route"):
        build_path(spec(VIA, [["a", "b"], ["b", "c"]]), route=-2)
    with pytest.raises(PathError, match="only 2 optimal routes"):
        build_path(spec(VIA, [["a", "b"], ["b", "c"]], closed=False), route=2)  # a-b-c, c-b-a


def test_load_path_spec_missing_and_bad_yaml(tmp_path):
    with pytest.raises(PathError, match="does not exist"):
        load_path_spec("nope.path.yaml", base_dir=tmp_path)
    (tmp_path / "bad.path.yaml").write_text("via_points: [\n")
    with pytest.raises(PathError, match="YAML"):
        load_path_spec("bad.path.yaml", base_dir=tmp_path)


# ------------------------------------------------------------------ bundled tubular paths
# The bundled paths are generated by casestudy.tubular (bench/) from its CHOSEN parameters; checked
# here against an independent implementation of the construction documented in docs/path.md.
R_T = 0.05


def _frames(rec):
    return {"m": (-2.5, 1.0, rec.end_height), "0": (0.0, 0.75, rec.centre_height),
            "p": (2.5, 1.0, rec.end_height)}


def _structure(rec=None):
    """Nodes, tube segments and faces of a tubular reconstruction (default: the bundled one)."""
    from casestudy.tubular import CHOSEN
    rec = CHOSEN if rec is None else rec
    nodes = {}
    for f, (y, hw, h) in _frames(rec).items():
        nodes[f"BL_{f}"] = np.array([-hw, y, R_T])
        nodes[f"BR_{f}"] = np.array([hw, y, R_T])
        nodes[f"TL_{f}"] = np.array([-hw, y, R_T + h])
        nodes[f"TR_{f}"] = np.array([hw, y, R_T + h])
    tubes = []
    for c in ("BL", "BR", "TL", "TR"):
        tubes += [(f"{c}_m", f"{c}_0"), (f"{c}_0", f"{c}_p")]
    for f in _frames(rec):
        if f == "0" and not rec.centre_frame:
            continue
        tubes += [(f"TL_{f}", f"TR_{f}"), (f"BL_{f}", f"TL_{f}"), (f"BR_{f}", f"TR_{f}")]
        if rec.floor_tubes:
            tubes.append((f"BL_{f}", f"BR_{f}"))
    faces = {}
    for a, b in (("m", "0"), ("0", "p")):
        faces[f"top_{a}{b}"] = [f"TL_{a}", f"TR_{a}", f"TR_{b}", f"TL_{b}"]
        faces[f"right_{a}{b}"] = [f"BR_{a}", f"TR_{a}", f"TR_{b}", f"BR_{b}"]
        faces[f"left_{a}{b}"] = [f"BL_{a}", f"TL_{a}", f"TL_{b}", f"BL_{b}"]
        faces[f"bottom_{a}{b}"] = [f"BL_{a}", f"BR_{a}", f"BR_{b}", f"BL_{b}"]
    return nodes, tubes, faces


def _offset_via_points(d, use_bottom, sign, lift_deg=0.0, rec=None, mode="planes", inset=None):
    """Documented construction: node + pinv(N) (d 1), N = unit face normals at the node.

    ``lift_deg``: at the bottom nodes (on the floor) the face normals are turned up by this angle
    towards +z, so the via point stays at distance d from the bottom chord but above the floor.
    ``mode="axis"``: the offset vector is rescaled to length d (d from the corner tube's axis).
    ``inset``: the end via points moved to |y| = 2.5 - inset.
    """
    from casestudy.tubular import PREVIOUS
    nodes, _, faces = _structure(PREVIOUS if rec is None else rec)
    centre = np.mean(list(nodes.values()), axis=0)
    normal = {}
    for k, c in faces.items():
        P = [nodes[x] for x in c]
        n = np.cross(P[1] - P[0], P[3] - P[0])
        n /= np.linalg.norm(n)
        assert abs(np.dot(P[2] - P[0], n)) < 1e-12        # planar trapezoid
        normal[k] = n if np.dot(np.mean(P, axis=0) - centre, n) > 0 else -n
    out = {}
    for name, p in nodes.items():
        N = np.array([sign * normal[f] for f in faces
                      if name in faces[f] and (use_bottom or not f.startswith("bottom"))])
        if lift_deg and name.startswith("B"):
            lift = np.radians(lift_deg)
            N = np.cos(lift) * N + np.sin(lift) * np.array([0.0, 0.0, 1.0])
        delta = np.linalg.pinv(N) @ np.full(len(N), d)
        if mode == "axis":
            delta *= d / np.linalg.norm(delta)
        v = p + delta
        if inset is not None and not name.endswith("_0"):
            v[1] = np.sign(v[1]) * (2.5 - inset)
        out[name] = v
    return out


def _seg_point_dist(P, a, b):
    ab = b - a
    t = np.clip((P - a) @ ab / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(P - (a + t[:, None] * ab), axis=1)


def _bundled_construction(case):
    """(d, use_bottom, sign, lift, mode, inset, n_P, closed) of the bundled path of ``case``."""
    from casestudy.tubular import CHOSEN as c
    if case == "tubular-outer":
        return (0.8, False, 1.0, c.outer_lift_deg, c.outer_offset_mode, None, 450, c.outer_closed)
    return (c.inner_offset, True, -1.0, 0.0, c.inner_offset_mode, c.inner_end_inset, 500, True)


@pytest.mark.parametrize("case", ["tubular-outer", "tubular-inner"])
def test_bundled_paths(case):
    from casestudy.tubular import CHOSEN, PLATFORM_HALF_DIAGONAL
    d, use_bottom, sign, lift, mode, inset, n_p, closed = _bundled_construction(case)
    s = load_path_spec(CASES / f"{case}.path.yaml")
    # via points follow the documented construction (to the 0.1 mm rounding of the file)
    expected = _offset_via_points(d, use_bottom, sign, lift, CHOSEN, mode, inset)
    nodes, tubes, _ = _structure()
    covered = {frozenset(t) for t in tubes if not (t[0][:2] == "BL" and t[1][:2] == "BR")}
    if case == "tubular-outer" and not CHOSEN.outer_end_frames:
        covered = {t for t in covered if any(v.endswith("_0") for v in t)}   # chords, centre
    if case == "tubular-outer" and not CHOSEN.outer_floor_chords:
        covered = {t for t in covered if not all(v[0] == "B" for v in t)}     # no bottom chords
    assert {frozenset(x) for x in s.segments} == covered
    used = {v for t in covered for v in t}
    assert set(s.via_points) == used
    for k, v in s.via_points.items():
        if mode == "tubes":      # d from the axis line of every tube direction at the node
            from casestudy.tubular import TUBES_OFFSET_TOL
            n = nodes[k]
            dirs = [np.eye(3)[0], np.eye(3)[2]] + [
                (nodes[b] - nodes[a]) / np.linalg.norm(nodes[b] - nodes[a]) for a, b in tubes
                if k in (a, b) and a[:2] == b[:2]]                       # chords: same corner
            q = np.asarray(v) - n
            for u in dirs:
                assert abs(np.linalg.norm(q - (q @ u) * u) - d) <= TUBES_OFFSET_TOL, k
            assert np.sign(q[0]) == np.sign(n[0]) and q[2] > 0, k            # outward, up
        else:
            assert np.allclose(v, expected[k], atol=6e-5), k
    p = build_path(s)
    assert p.n_points == n_p and p.closed == closed
    P = p.positions
    assert np.all((P[:, 0] >= -2.25) & (P[:, 0] <= 2.25) & (P[:, 1] >= -3.5) & (P[:, 1] <= 3.5)
                  & (P[:, 2] >= 0.125) & (P[:, 2] <= 4.0))
    # clear of every tube by r_t + the platform's half-diagonal: path points and the segments
    # themselves (dense sampling)
    clear = R_T + PLATFORM_HALF_DIAGONAL
    t = np.linspace(0, 1, 401)[:, None]
    dense = np.vstack([p.via_points[a] + t * (p.via_points[b] - p.via_points[a])
                       for a, b in p.segments])
    for a, b in tubes:
        assert _seg_point_dist(P, nodes[a], nodes[b]).min() >= clear
        assert _seg_point_dist(dense, nodes[a], nodes[b]).min() >= clear


def test_bundled_problem_loads_path_and_capsules():
    model = pytest.importorskip("rcdpr.model")
    pr = model.load_problem("tubular-outer")
    assert isinstance(pr.path, PathSpec)
    p = build_path(pr.path, pr.task.rotation)
    assert p.n_points == 450
    p0, p1, r = pr.environment.capsules()
    nodes, tubes, _ = _structure()
    # the environment's tubes are the reconstruction's tubes
    assert len(r) == len(tubes) and np.allclose(r, R_T)
    ends = {frozenset(map(tuple, np.round([a, b], 6))) for a, b in zip(p0, p1)}
    assert ends == {frozenset(map(tuple, np.round([nodes[a], nodes[b]], 6))) for a, b in tubes}


# ------------------------------------------------------------------ CLI
def test_cli_writes_csv_json_png(tmp_path, capsys):
    from rcdpr.cli import main
    rc = main(["path", str(CASES / "tubular-inner.path.yaml"), "--out", str(tmp_path), "--route", "1"])
    assert rc == 0
    out = capsys.readouterr().out
    assert "n_P = 500" in out and "supplementary segments (5" in out
    doc = json.loads((tmp_path / "tubular-inner.path.json").read_text())
    assert doc["route_index"] == 1 and len(doc["points"]) == 500
    rows = (tmp_path / "tubular-inner.path.csv").read_text().splitlines()
    assert rows[0] == "index,x,y,z,qx,qy,qz,qw,segment,leg,via,via_name" and len(rows) == 501
    assert (tmp_path / "tubular-inner.path.png").stat().st_size > 10_000
    p0 = build_path(load_path_spec(CASES / "tubular-inner.path.yaml"), route=0)
    assert doc["route"] != p0.route and doc["length"] == pytest.approx(p0.length)
    assert not list(tmp_path.glob(".tmp-*"))


def test_cli_bad_input_exits_2(tmp_path, capsys):
    from rcdpr.cli import main
    bad = tmp_path / "bad.path.yaml"
    bad.write_text(yaml.safe_dump(dict(via_points=VIA, segments=[["a", "q"]], n_points=5)))
    assert main(["path", str(bad), "--out", str(tmp_path)]) == 2
    assert "path.segments[0]" in capsys.readouterr().err
    assert main(["path", str(CASES / "tubular-outer.path.yaml"), "--route", "-1"]) == 2


# ------------------------------------------------------------------ bounded work (hostile paths)
def _chain(n):
    via = {f"p{k}": [k * 0.01, (k % 7) * 0.01, 0.0] for k in range(n)}
    return spec(via, [[f"p{k}", f"p{k + 1}"] for k in range(n - 1)], n_points=2 * n)


def test_long_chain_is_iterative_and_sparse():
    """A 3,000-via-point chain: no recursion (it ended in RecursionError) and no via x via
    array (3,000^2 x 3 floats = 216 MB; 10,000 via points needed 2.4 GB)."""
    import sys
    import tracemalloc
    s = _chain(3000)
    old = sys.getrecursionlimit()
    tracemalloc.start()
    sys.setrecursionlimit(300)
    try:
        p = build_path(s)
    finally:
        sys.setrecursionlimit(old)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    assert peak < 40e6
    assert p.route == [f"p{k}" for k in range(3000)] and p.route_options == 2


def test_euler_trail_is_fleurys_trail():
    """Hierholzer (lowest edge first, O(E log E)) gives exactly Fleury's lexicographic trail."""
    from rcdpr.path.route import euler_trail
    for seed in range(400):
        _check_euler_trail(np.random.default_rng(seed), euler_trail)


def _check_euler_trail(rng, euler_trail):
    n = int(rng.integers(2, 9))
    counts: dict = {}
    for _ in range(int(rng.integers(1, 14))):
        a, b = sorted(rng.choice(n, 2, replace=False).tolist())
        counts[(a, b)] = counts.get((a, b), 0) + 1
    g = nx.MultiGraph()
    for (a, b), k in counts.items():
        g.add_edges_from([(a, b)] * k)
    odd = [v for v in g.nodes if g.degree(v) % 2]
    if not nx.is_connected(g) or len(odd) not in (0, 2):
        return
    start = int(rng.choice(odd if odd else list(g.nodes)))
    t = euler_trail(counts, start, n)
    assert t == fleury(counts, start, n) and is_euler_trail(t, counts)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("start", [None, "v1"])
def test_dummy_vertex_matching_finds_the_optimal_ends(seed, start, monkeypatch):
    """Above TIE_ENUM_MAX_T the trail ends come from one matching with dummy vertices; the
    route length equals the exhaustive search over every pair of ends (itself checked against
    brute force above)."""
    import rcdpr.path.route as route
    via, segs = random_graph(700 + seed, n_v=7, n_e=9 + seed % 4)
    kw = dict(closed=False) if start is None else dict(closed=False, start=start)
    exact = build_path(spec(via, segs, **kw))
    monkeypatch.setattr(route, "TIE_ENUM_MAX_T", 0)
    fast = build_path(spec(via, segs, **kw))
    assert fast.length == pytest.approx(exact.length, rel=1e-12)
    if start is not None:
        assert fast.route[0] == start


def test_too_many_odd_via_points_refused_naming_the_limit(monkeypatch):
    import rcdpr.path.route as route
    monkeypatch.setattr(route, "MAX_ODD_VIA_POINTS", 4)
    via = {"c": [0, 0, 0], **{f"l{k}": [np.cos(k), np.sin(k), 0.0] for k in range(6)}}
    s = spec(via, [["c", f"l{k}"] for k in range(6)])
    with pytest.raises(PathError, match=r"segments: 6 via points .* at most 4"):
        build_path(s)


def test_path_has_a_deadline_and_a_cancel_flag():
    from rcdpr.deadline import Deadline
    from rcdpr.errors import Cancelled, DeadlineExceeded
    s = _chain(400)
    with pytest.raises(Cancelled, match="path"):
        build_path(s, should_cancel=lambda: True)
    d = Deadline("path", 1e-9)
    with pytest.raises(DeadlineExceeded):
        build_path(s, should_cancel=d)


def test_route_enumeration_is_work_bounded(monkeypatch):
    import rcdpr.path.route as route
    s = load_path_spec(CASES / "tubular-inner.path.yaml")
    full = build_path(s)
    monkeypatch.setattr(route, "ROUTE_ENUM_WORK", 50)
    import rcdpr.path.discretize as disc
    monkeypatch.setattr(disc, "_iter_routes",
                        lambda *a, **k: route._iter_routes(*a, **{**k, "work": 50}))
    small = build_path(s)
    assert small.route == full.route and small.route_options is None
    with pytest.raises(PathError, match="route: route 999 is beyond"):
        build_path(s, route=999)
