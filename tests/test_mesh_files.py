"""Mesh files read by content (never by suffix), bounded before parsing; meshes of several bodies.

Reproduced first: a ``.zip`` / ``.bz2`` "mesh" was inflated by trimesh (a 972 KB zip of zero
triangles took the CLI to 5.0 GB, a 737-byte bz2 to 2.1 GB) and the triangle count had no bound;
an L drawn as two overlapping boxes in one STL (not watertight: an edge of four faces) enclosed
nothing, so ``rcdpr path`` accepted a via point inside the machine.
"""

from __future__ import annotations

import bz2
import gzip
import io
import lzma
import pathlib
import tracemalloc
import zipfile

import numpy as np
import pytest
import trimesh
import yaml
from numpy.testing import assert_array_equal

from rcdpr import admission
from rcdpr.cli import main
from rcdpr.constraints import mesh as M
from rcdpr.errors import PathError, ProblemError
from rcdpr.model import environment, mesh_file, parse_problem
from rcdpr.model.mesh_bodies import mesh_bodies

from test_model import small_problem


def _stl(mesh) -> bytes:
    return trimesh.exchange.stl.export_stl(mesh)


def _mesh_problem(tmp_path, name, data, **extra) -> dict:
    (tmp_path / name).write_bytes(data)
    d = small_problem()
    d["environment"] = {"objects": [{"type": "mesh", "name": "machine", "file": name, **extra}]}
    return d


def _error(d, tmp_path) -> ProblemError:
    with pytest.raises(ProblemError) as info:
        parse_problem(d, base_dir=tmp_path)
    return info.value


# --------------------------------------------------------------------------- compressed files
def _zip_bomb() -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z, z.open("a.stl", "w") as f:
        zeros = bytes(1 << 22)
        for _ in range(64):                  # 256 MiB inflated, ~250 KB compressed
            f.write(zeros)
    return buf.getvalue()


@pytest.mark.parametrize("suffix", ["zip", "stl"])
def test_a_zip_is_refused_without_inflating_it(tmp_path, suffix):
    d = _mesh_problem(tmp_path, f"m.{suffix}", _zip_bomb())
    tracemalloc.start()
    try:
        e = _error(d, tmp_path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert e.field == "environment.objects[0].file"
    assert "is a zip file: compressed and archive files are not read" in str(e)
    assert peak < 16 * 2 ** 20, peak          # the 256 MiB were never inflated


@pytest.mark.parametrize("kind, compress", [("bzip2", bz2.compress), ("gzip", gzip.compress),
                                            ("xz", lzma.compress)])
def test_compressed_stl_is_refused(tmp_path, kind, compress):
    data = compress(_stl(trimesh.creation.box()))
    for name in (f"m.stl.{kind}", "m.stl"):
        e = _error(_mesh_problem(tmp_path, name, data), tmp_path)
        assert f"is a {kind} file" in str(e) and e.field == "environment.objects[0].file"


def test_unsupported_formats_are_refused_by_content(tmp_path):
    off = trimesh.exchange.off.export_off(trimesh.creation.box()).encode()
    glb = trimesh.creation.box().export(file_type="glb")
    for data, name in ((off, "m.off"), (off, "m.stl"), (glb, "m.glb"),
                       (np.random.default_rng(1).bytes(2000), "m.stl")):
        e = _error(_mesh_problem(tmp_path, name, data), tmp_path)
        assert e.field == "environment.objects[0].file", e
        assert "compressed" in str(e) or "not a mesh file of a known format" in str(e), e


# --------------------------------------------------------------------------- formats by content
def _formats(mesh):
    return {"stl": _stl(mesh),
            "stl_ascii": trimesh.exchange.stl.export_stl_ascii(mesh).encode(),
            "obj": trimesh.exchange.obj.export_obj(mesh).encode(),
            "ply": trimesh.exchange.ply.export_ply(mesh, encoding="binary"),
            "ply_ascii": trimesh.exchange.ply.export_ply(mesh, encoding="ascii")}


@pytest.mark.parametrize("fmt", ["stl", "stl_ascii", "obj", "ply", "ply_ascii"])
def test_each_format_is_read_whatever_the_suffix(tmp_path, fmt):
    box = trimesh.creation.box(extents=[0.2, 0.3, 0.4])
    data = _formats(box)[fmt]
    for name in (f"m.{fmt.split('_')[0]}", "m.bin", "m.zip"):
        p = parse_problem(_mesh_problem(tmp_path, name, data), base_dir=tmp_path)
        (mesh,) = p.environment.meshes()
        assert len(mesh.faces) == 12 and np.isclose(mesh.volume, 0.024)


def test_binary_stl_reader_is_trimesh_load_to_the_bit():
    """Same vertices (order, values) and faces as ``trimesh.load``: near-duplicates (merged by
    trimesh's 1e-8 rounding), shared vertices, two bodies, a sphere."""
    near = trimesh.creation.box(extents=[0.02, 0.02, 0.02])
    near.vertices[3] += 3e-9                  # survives float32 at 0.01 m; rounds to 1e-8
    meshes = [near, trimesh.creation.icosphere(3), l_shape_as_drawn(),
              trimesh.creation.torus(1.0, 0.3, major_sections=40, minor_sections=20)]
    for m in meshes:
        data = _stl(m)
        ref = trimesh.load(io.BytesIO(data), file_type="stl", force="mesh")
        got = mesh_file.load_mesh(data, "m.stl")
        assert_array_equal(got.vertices, ref.vertices)
        assert_array_equal(got.faces, ref.faces)


def test_obj_triangle_count_matches_trimesh():
    rng = np.random.default_rng(3)
    lines = [f"v {x} {y} {z}" for x, y, z in rng.uniform(size=(40, 3))]
    n_tri = 0
    for k in range(60):                      # triangles, quads and polygons, with v/vt/vn refs
        n = int(rng.integers(3, 7))
        idx = rng.choice(40, n, replace=False) + 1
        lines.append("f " + " ".join(f"{i}//{i}" if k % 3 else str(i)
                                                               for i in idx) + ("\r" if k % 5 == 0 else ""))
        n_tri += n - 2
    lines += ["vn 0 0 1"] * 40 + ["# f 1 2 3 4", "usemtl x"]
    data = "\n".join(lines).encode()
    assert mesh_file.count_triangles(data, "obj", "m.obj") == n_tri
    mesh = trimesh.load(io.BytesIO(data), file_type="obj", force="mesh", process=False)
    assert len(mesh.faces) == n_tri
    # an indented face line is counted too (trimesh skips it): the count is an upper bound
    indented = data.replace(b"\nf ", b"\n  f ", 5)
    assert mesh_file.count_triangles(indented, "obj", "m.obj") == n_tri


@pytest.mark.parametrize("fmt", ["stl", "stl_ascii", "obj", "ply", "ply_ascii"])
def test_the_triangle_limit_comes_before_parsing(tmp_path, monkeypatch, fmt):
    data = _formats(trimesh.creation.icosphere(1))[fmt]             # 80 triangles
    monkeypatch.setattr(mesh_file, "MAX_TRIANGLES", 79)

    def no_parse(*a, **k):
        raise AssertionError("parsed before the count was checked")

    monkeypatch.setattr(trimesh, "load", no_parse)
    monkeypatch.setattr(trimesh, "Trimesh", no_parse)
    e = _error(_mesh_problem(tmp_path, "m.mesh", data), tmp_path)
    assert isinstance(e, admission.AdmissionError)
    assert e.field == "environment.objects[0].file"
    assert "80 triangles is more than the limit of 79" in str(e)


def test_the_limit_is_documented():
    root = pathlib.Path(__file__).resolve().parents[1]
    text = f"{admission.MAX_MESH_TRIANGLES:,}"
    assert text in (root / "docs" / "problem-format.md").read_text()
    assert text in (root / "docs" / "collision.md").read_text()


# --------------------------------------------------------------------------- bodies, inside
def l_shape_as_drawn():
    """An L machine drawn as two overlapping boxes in one STL (as CAD exports are): once read,
    the boxes share the vertical edge at the origin (an edge of four faces), so trimesh calls it
    not watertight."""
    a = trimesh.creation.box(extents=[2.0, 1.0, 1.0]).apply_translation([1.0, 0.5, 0.5])
    b = trimesh.creation.box(extents=[1.0, 2.0, 1.0]).apply_translation([0.5, 1.0, 0.5])
    return trimesh.util.concatenate([a, b])


def _l_problem(tmp_path, via, pose=(0.3, -0.2, 0.4)):
    d = _mesh_problem(tmp_path, "l.stl", _stl(l_shape_as_drawn()), scale=0.4,
                      pose={"position": list(pose)})
    above = np.asarray(via, float) + (0.0, 0.0, 0.6)          # A -> V comes straight down
    d["path"] = {"via_points": {"A": above.tolist(), "V": [float(c) for c in via]},
                 "segments": [["A", "V"]], "n_points": 20}
    return d


def _l_world(x, pose=(0.3, -0.2, 0.4)):
    """Inside the L (independent: the two boxes' inequalities), world points x (n, 3)."""
    q = (np.asarray(x) - pose) / 0.4
    in_a = np.all((q > [0, 0, 0]) & (q < [2, 1, 1]), axis=-1)
    in_b = np.all((q > [0, 0, 0]) & (q < [1, 2, 1]), axis=-1)
    return in_a | in_b


def test_the_drawn_l_reproduces_the_non_watertight_mesh(tmp_path):
    m = mesh_file.load_mesh(_stl(l_shape_as_drawn()), "l.stl")
    assert not m.is_watertight                      # what made the inside test skip it
    b = mesh_bodies(m.faces, len(m.vertices))
    assert b.count == 1 and b.closed.all()          # one body (shared vertices), no boundary


@pytest.mark.parametrize("where, q", [("box a only", (1.6, 0.5, 0.5)), ("box b only", (0.5, 1.6, 0.5)),
                                      ("the overlap", (0.5, 0.5, 0.5))])
def test_a_via_point_inside_the_drawn_l_is_refused(tmp_path, where, q):
    via = np.asarray(q) * 0.4 + (0.3, -0.2, 0.4)
    with pytest.raises(PathError) as info:
        parse_problem(_l_problem(tmp_path, via), base_dir=tmp_path)
    assert info.value.field == "path.via_points.V", where
    assert "inside environment.objects[0] (mesh 'machine')" in str(info.value)


def test_a_via_point_outside_the_drawn_l_is_accepted(tmp_path):
    via = np.asarray((1.6, 1.6, 0.5)) * 0.4 + (0.3, -0.2, 0.4)        # in the L's notch
    p = parse_problem(_l_problem(tmp_path, via), base_dir=tmp_path)
    p.discretized_path()


def test_rcdpr_path_refuses_the_via_point_inside_the_l(tmp_path, capsys):
    via = np.asarray((0.5, 1.6, 0.5)) * 0.4 + (0.3, -0.2, 0.4)
    d = _l_problem(tmp_path, via)
    (tmp_path / "cell.yaml").write_text(yaml.safe_dump(d))
    assert main(["path", str(tmp_path / "cell.yaml"), "--out", str(tmp_path), "--no-plot"]) == 2
    err = capsys.readouterr().err
    assert "path.via_points.V" in err and "mesh 'machine'" in err and "Traceback" not in err


def test_inside_the_drawn_l_against_its_boxes_by_dense_sampling(tmp_path):
    p = parse_problem(_l_problem(tmp_path, (-1.0, -0.8, 1.2)), base_dir=tmp_path)
    (obj,) = p.environment.objects
    rng = np.random.default_rng(7)
    x = rng.uniform([0.2, -0.3, 0.3], [1.2, 0.7, 0.9], (4000, 3))
    q = (x - (0.3, -0.2, 0.4)) / 0.4
    # away from the faces (the surface itself is outside, by either method within rounding)
    clear = np.min(np.abs(np.concatenate([q, q - 1, q - 2], axis=1)), axis=1) > 1e-6
    assert_array_equal(obj.contains(x)[clear], _l_world(x)[clear])
    assert 0.2 < _l_world(x).mean() < 0.8
    # the map's test (segments starting inside count as colliding) says the same
    (world,) = p.environment.meshes()
    assert_array_equal(M.mesh_index(world).inside(x)[clear], _l_world(x)[clear])


def ray_parity(x, tri):
    """Inside a closed triangle surface by the parity of a ray's crossings (Moeller-Trumbore;
    one fixed, generic direction: no ray of the random points meets an edge)."""
    d = np.array([1.0, 0.3124, 0.1737])
    d /= np.linalg.norm(d)
    a, e1, e2 = tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    p = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, p)
    s = x[:, None, :] - a[None]
    u = np.einsum("kij,ij->ki", s, p) / det
    q = np.cross(s, e1[None])
    v = np.einsum("ij,kij->ki", np.broadcast_to(d, e1.shape), q) / det
    t = np.einsum("ij,kij->ki", e2, q) / det
    hit = (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
    return hit.sum(axis=1) % 2 == 1


def test_separate_and_open_bodies(tmp_path, caplog):
    """A ball, a box and an open box (one face missing) in one file: inside the ball or the box
    is refused; inside the open box is not (it encloses nothing), and the load warns about it.
    Against ray parity on each closed body (independent of the winding number)."""
    ball = trimesh.creation.icosphere(2, radius=0.3)
    box = trimesh.creation.box(extents=[0.4, 0.4, 0.4]).apply_translation([1.0, 0.0, 0.0])
    open_box = trimesh.creation.box(extents=[0.4, 0.4, 0.4]).apply_translation([-1.0, 0.0, 0.0])
    open_box.faces = open_box.faces[2:]
    both = trimesh.util.concatenate([ball, box, open_box])
    with caplog.at_level("WARNING", logger=environment.__name__):
        p = parse_problem(_mesh_problem(tmp_path, "three.stl", _stl(both)), base_dir=tmp_path)
    (obj,) = p.environment.objects
    assert obj.bodies.count == 3 and obj.bodies.closed.tolist() == [True, True, False]
    warning = " ".join(r.getMessage() for r in caplog.records)
    assert "1 of 3 bodies are open (body 2 (10 triangles" in warning
    assert "a platform point inside them is not refused" in warning
    x = np.random.default_rng(2).uniform([-1.3, -0.4, -0.4], [1.3, 0.4, 0.4], (3000, 3))
    ref = ray_parity(x, ball.triangles) | ray_parity(x, box.triangles)
    assert_array_equal(obj.contains(x), ref)
    assert 0.05 < ref.mean() < 0.5
    assert not obj.contains([[-1.0, 0.0, 0.0]]).any()
    assert obj.contains([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]).all()


def test_a_watertight_single_body_keeps_the_inside_rule_to_the_bit():
    mesh = trimesh.creation.torus(1.0, 0.3, major_sections=48, minor_sections=24)
    assert mesh.is_watertight
    x = np.random.default_rng(9).uniform(-1.4, 1.4, (2000, 3))
    before = np.abs(environment.winding_number(x, mesh.triangles)) > 0.5     # the rule of before
    got = environment.inside_closed_bodies(x, mesh.triangles, mesh_bodies(mesh.faces, len(mesh.vertices)))
    assert_array_equal(got, before)
    assert 0.05 < got.mean() < 0.5


def test_a_mesh_in_a_ros_request_has_the_same_triangle_limit(monkeypatch):
    """``shape_msgs/Mesh`` in a request (rcdpr.app.requests): the one check, before the
    mesh is converted or written."""
    from rcdpr.app.requests import build_problem, load_robot_description

    from test_requests import small_request

    monkeypatch.setattr(mesh_file, "MAX_TRIANGLES", 11)
    box = trimesh.creation.box(extents=[0.4, 0.4, 0.4])
    env = [{"kind": "mesh", "vertices": box.vertices.tolist(), "triangles": box.faces.tolist(),
            "position": [1.0, 0.0, 0.5]}]
    with pytest.raises(admission.AdmissionError) as info:
        build_problem(small_request(environment=env), load_robot_description("tubular-inner"))
    assert info.value.field == "environment[0].triangles"
    assert "12 triangles is more than the limit of 11" in str(info.value)


def test_a_body_with_a_flipped_face_is_open():
    """Inconsistent orientation leaves a boundary (u -> v twice, v -> u never): reported open
    rather than given a winding number that is not an integer."""
    box = trimesh.creation.box()
    faces = box.faces.copy()
    faces[0] = faces[0, ::-1]
    b = mesh_bodies(faces, len(box.vertices))
    assert b.count == 1 and not b.closed.any() and b.boundary[0] == 3
    assert mesh_bodies(box.faces, len(box.vertices)).closed.all()


@pytest.mark.parametrize("make", ["torus", "l_as_drawn", "three_bodies"])
def test_the_ray_path_of_large_inside_tests_equals_the_winding_number(monkeypatch, make):
    """Above RAY_WORK pairs the inside test counts signed ray crossings through the AABB tree:
    the same decisions as the winding number, at random points and at the mesh's own vertices,
    edge midpoints and face centres (ambiguous rays: decided by the winding number)."""
    from rcdpr.model._mesh_tree import LEAF_SIZE, build_tree

    if make == "torus":
        mesh = trimesh.creation.torus(1.0, 0.3, major_sections=40, minor_sections=20)
    elif make == "l_as_drawn":
        mesh = mesh_file.load_mesh(_stl(l_shape_as_drawn()), "l.stl")
    else:
        ball = trimesh.creation.icosphere(2, radius=0.3)
        box = trimesh.creation.box(extents=[0.4, 0.4, 0.4]).apply_translation([1.0, 0.0, 0.0])
        open_box = trimesh.creation.box(extents=[0.4, 0.4, 0.4]).apply_translation([-1.0, 0.0, 0.0])
        open_box.faces = open_box.faces[2:]
        mesh = trimesh.util.concatenate([ball, box, open_box])
    bodies = mesh_bodies(mesh.faces, len(mesh.vertices))
    tri = np.ascontiguousarray(mesh.triangles)
    lo, hi = mesh.bounds
    rng = np.random.default_rng(5)
    x = np.vstack([rng.uniform(lo - 0.2, hi + 0.2, (3000, 3)), mesh.vertices,
                   tri.mean(axis=1), 0.5 * (tri[:, 0] + tri[:, 1])])
    reference = environment.inside_closed_bodies(x, tri, bodies)            # winding numbers
    tree = build_tree(tri, LEAF_SIZE)
    monkeypatch.setattr(environment, "RAY_WORK", 0)
    for parallel in (False, True):
        got = environment.inside_closed_bodies(x, tri, bodies, parallel=parallel, tree=lambda: tree)
        assert_array_equal(got, reference)
    assert 0.05 < reference[:3000].mean() < 0.6
