"""rcdpr.app.requests: problems from plain data (ROS terms) and safe case/file resolution."""

import os

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

from rcdpr.errors import PathError, ProblemError, UnknownCaseError
from rcdpr.model import load_problem
from rcdpr.app.requests import (FileNotAllowedError, build_problem, load_robot_description,
                                request_from_problem, resolve_case, resolve_file)


@pytest.fixture(scope="module")
def inner():
    return load_problem("tubular-inner")


@pytest.fixture(scope="module")
def robot():
    return load_robot_description("tubular-inner")


def small_request(**over):
    req = {"via_points": [[0.0, -1.0, 1.0], [0.0, 1.0, 1.0], [0.5, 1.0, 1.5]],
           "segments": [[0, 1], [1, 2]], "n_points": 20,
           "process_wrench_min": [-30, -30, 0, 0, 0, 0], "process_wrench_max": [30, 30, 0, 0, 0, 0],
           "environment": [{"kind": "sphere", "dimensions": [0.1], "position": [1.0, 0.0, 0.5]}]}
    req.update(over)
    return req


# ------------------------------------------------------------------------ round trip vs YAML
def test_ros_terms_round_trip_reproduces_the_bundled_case(inner, robot):
    """The bundled inner case sent in ROS terms gives the same problem (independent: the YAML)."""
    q = build_problem(request_from_problem(inner), robot)
    a, b = inner.canonical(), q.canonical()
    for key in ("robot", "layout", "task", "path"):
        assert a[key] == b[key], key
    assert len(a["environment"]) == len(b["environment"]) == 20
    for oa, ob in zip(a["environment"], b["environment"]):
        assert oa["type"] == ob["type"] == "capsule"
        assert_allclose(ob["p0"], oa["p0"], atol=1e-12)
        assert_allclose(ob["p1"], oa["p1"], atol=1e-12)
        assert ob["radius"] == oa["radius"]
    assert q.configurations().n_configs == 810


def test_primitives_are_posed_like_solid_primitive(robot):
    """Cylinder/capsule axis along the object z, centred at the pose; box size = full edges."""
    R = Rotation.from_euler("xyz", [0.3, -0.2, 0.5])
    q = R.as_quat()  # [x, y, z, w]
    env = [{"kind": "capsule", "dimensions": [2.0, 0.05], "position": [1, 2, 3], "orientation": q},
           {"kind": "box", "dimensions": [0.2, 0.4, 0.6], "position": [0, 0, 1]},
           {"kind": "cylinder", "dimensions": [1.0, 0.1, 99.0], "position": [0, 0, 0.5]}]
    p = build_problem(small_request(environment=env), robot)
    cap = p.canonical()["environment"][0]
    axis = R.apply([0.0, 0.0, 1.0])
    assert_allclose(cap["p0"], np.array([1, 2, 3]) - axis, atol=1e-12)
    assert_allclose(cap["p1"], np.array([1, 2, 3]) + axis, atol=1e-12)
    box = p.canonical()["environment"][1]
    assert box["size"] == [0.2, 0.4, 0.6] and box["center"] == [0.0, 0.0, 1.0]
    p0, p1, r = p.environment.cylinders()
    assert_allclose(p0, [[0, 0, 0]])
    assert_allclose(p1, [[0, 0, 1]])
    assert_allclose(r, [0.1])


def test_mesh_request_matches_trimesh_and_hashes_stably(robot):
    import trimesh
    box = trimesh.creation.box(extents=[0.4, 0.4, 0.4])
    env = [{"kind": "mesh", "vertices": box.vertices.tolist(), "triangles": box.faces.tolist(),
            "position": [0.0, 0.0, 1.0]}]
    p1 = build_problem(small_request(environment=env), robot)
    p2 = build_problem(small_request(environment=env), robot)
    (m,) = p1.environment.meshes()
    assert_allclose(m.bounds, [[-0.2, -0.2, 0.8], [0.2, 0.2, 1.2]])
    assert p1.canonical() == p2.canonical()          # same bytes -> same sha256 -> same map key


# ------------------------------------------------------------ the same map key as a YAML problem
def _yaml_form(request, robot_description, tmp_path):
    """The problem of ``request`` written as a problem file would give it (independent of
    :func:`build_problem`'s objects): a ``path`` and ``task`` mapping, obstacles as mappings,
    each mesh as an OBJ file of its arrays (``repr`` floats, 1-based faces), then parsed.
    """
    from rcdpr.model import parse_problem
    from rcdpr.rotations import matrix_to_quaternion, matrix_to_rpy, quaternion_to_matrix

    def quat(q):
        return matrix_to_quaternion(quaternion_to_matrix(q)).tolist()

    names = request.get("via_point_names") or [f"N{k}" for k in range(len(request["via_points"]))]
    segs = [[names[a], names[b]] for a, b in request["segments"]]
    path = {"via_points": {n: list(map(float, p)) for n, p in zip(names, request["via_points"])},
            "segments": segs}
    ors = [{"segment": s, "rpy": matrix_to_rpy(quaternion_to_matrix(q)).tolist()}
           for s, q in zip(segs, request.get("segment_orientations") or ()) if q is not None]
    if ors:
        path["orientations"] = ors
    if request.get("start") is not None:
        path["start"] = names[request["start"]]
    if request.get("closed") is not None:
        path["closed"] = request["closed"]
    if request.get("n_points"):
        path["n_points"] = int(request["n_points"])
    elif request.get("spacing"):
        path["spacing"] = float(request["spacing"])
    else:
        path["n_points"] = 500
    task = dict(robot_description["task"])
    if request.get("orientation") is not None:
        task["orientation"] = {"quaternion": quat(request["orientation"])}
    for key in ("process_wrench_min", "process_wrench_max", "mass"):
        if request.get(key) is not None:
            task[key] = request[key]
    for key in ("position_error_max", "orientation_error_max"):
        if request.get(key) is not None and len(request[key]):
            v = list(map(float, request[key]))
            task[key] = v[0] if len(v) == 1 else v
    objects = []
    for k, o in enumerate(request.get("environment") or ()):
        d = {"type": o["kind"], "pose": {"position": list(map(float, o.get("position", (0, 0, 0)))),
                                         "quaternion": quat(o.get("orientation", (0, 0, 0, 0)))}}
        if o["kind"] == "box":
            d["size"] = list(map(float, o["dimensions"]))
        elif o["kind"] == "sphere":
            d["radius"] = float(o["dimensions"][0])
        elif o["kind"] in ("capsule", "cylinder"):
            h, r = o["dimensions"]
            d.update(p0=[0.0, 0.0, -h / 2], p1=[0.0, 0.0, h / 2], radius=float(r))
        else:
            lines = ["# rcdpr request mesh"]
            lines += ["v %r %r %r" % tuple(map(float, v)) for v in np.asarray(o["vertices"])]
            lines += ["f %d %d %d" % tuple(int(i) + 1 for i in t) for t in np.asarray(o["triangles"])]
            (tmp_path / f"mesh{k}.obj").write_text("\n".join(lines) + "\n")
            d["file"] = f"mesh{k}.obj"
        objects.append(d)
    return parse_problem({"name": "yaml-form", "robot": robot_description["robot"],
                          "layout": robot_description["layout"], "task": task,
                          "environment": {"objects": objects}, "path": path}, base_dir=tmp_path)


def _same_key(request, robot_description, tmp_path):
    from rcdpr.mapping.key import map_key

    new = build_problem(request, robot_description)
    old = _yaml_form(request, robot_description, tmp_path)
    assert new.canonical() == old.canonical()
    assert (map_key(new, new.discretized_path()) == map_key(old, old.discretized_path()))
    return new, old


@pytest.mark.parametrize("case", ["tubular-inner", "tubular-outer"])
def test_request_of_a_bundled_case_has_its_map_key(case, tmp_path):
    """A bundled case sent in ROS terms: the same map key as its YAML form."""
    _same_key(request_from_problem(load_problem(case)), load_robot_description(case), tmp_path)


def test_request_with_the_cell12_stl_mesh_has_the_map_key_of_its_obj_file(tmp_path):
    """examples/cells/cell12 with its STL machine sent as arrays (as ``shape_msgs/Mesh``): the
    same problem and map key as the YAML form with the arrays as an OBJ file; the mesh is the
    one trimesh reads from that file (vertices and faces), and lies where the STL's does.
    """
    import pathlib

    cell = pathlib.Path(__file__).resolve().parent.parent / "examples" / "cells" / "cell12"
    problem = load_problem(cell / "cell12.yaml")
    stl = next(o for o in problem.environment.objects if o.type == "mesh")
    local = stl._local                                # object frame, as the STL was read
    req = request_from_problem(problem.model_copy(update={"environment": type(
        problem.environment)(objects=[o for o in problem.environment.objects if o.type != "mesh"])}))
    req["environment"].append({"kind": "mesh", "name": "machine", "vertices": local.vertices,
                               "triangles": local.faces,
                               "position": list(stl.pose.position),
                               "orientation": [0.0, 0.0, 0.0, 1.0]})
    new, old = _same_key(req, load_robot_description(cell / "cell12.yaml"), tmp_path)
    (m_new,), (m_old,) = new.environment.meshes(), old.environment.meshes()
    assert np.array_equal(m_new.vertices, m_old.vertices) and np.array_equal(m_new.faces, m_old.faces)
    assert_allclose(m_new.bounds, problem.environment.meshes()[0].bounds, atol=1e-12)


def test_request_with_spheres_boxes_cylinders_and_meshes_has_the_map_key_of_its_yaml(robot, tmp_path):
    import trimesh

    box = trimesh.creation.box(extents=[0.3, 0.2, 0.4])
    ico = trimesh.creation.icosphere(subdivisions=2, radius=0.15)
    q = Rotation.from_euler("xyz", [0.2, -0.4, 0.9]).as_quat().tolist()
    env = [{"kind": "sphere", "name": "ball", "dimensions": [0.1], "position": [1.0, 0.0, 0.5]},
           {"kind": "box", "dimensions": [0.2, 0.3, 0.4], "position": [-1.0, 0.5, 0.4],
            "orientation": q},
           {"kind": "cylinder", "dimensions": [0.5, 0.05], "position": [0.0, -1.5, 0.3]},
           {"kind": "capsule", "dimensions": [0.4, 0.05], "position": [0.8, 1.5, 0.3],
            "orientation": q},
           {"kind": "mesh", "name": "crate", "vertices": box.vertices.tolist(),
            "triangles": box.faces.tolist(), "position": [1.2, -1.0, 0.3], "orientation": q},
           {"kind": "mesh", "vertices": ico.vertices, "triangles": ico.faces,
            "position": [-1.2, -1.0, 0.4]}]
    req = small_request(environment=env, segment_orientations=[None, [0.0, 0.0, 0.3, 1.0]],
                        position_error_max=[0.01], orientation_error_max=[0.01, 0.02, 0.03],
                        mass=7.5, start=1, closed=False)
    _same_key(req, robot, tmp_path)


def test_defaults_and_overrides(robot):
    p = build_problem(small_request(mass=12.5, orientation=[0, 0, 0, 0]), robot)
    assert p.task.mass == 12.5
    assert_allclose(p.task.rotation, np.eye(3))
    assert p.path.n_points == 20
    p = build_problem(small_request(n_points=0, spacing=None), robot)
    assert p.path.n_points == 500
    p = build_problem(small_request(n_points=0, spacing=0.1, start=2, closed=False), robot)
    assert p.path.spacing == 0.1 and p.path.start == "N2" and p.path.closed is False


def test_segment_orientations_and_pose_error_limits_match_the_yaml_form(robot):
    """Per-segment orientation (quaternion) and pose-error limits of a request give the problem
    the YAML form gives (independent: ``path.orientations`` in roll/pitch/yaw, ``task`` limits)."""
    rpy = [0.1, -0.2, 0.3]
    q = Rotation.from_euler("xyz", rpy).as_quat().tolist()
    p = build_problem(small_request(segment_orientations=[[0, 0, 0, 0], q],
                                    position_error_max=[0.002], orientation_error_max=[0.01, 0.02,
                                                                                         0.03]),
                      robot)
    assert_allclose(p.task.position_error_max, [0.002] * 3)
    assert_allclose(p.task.orientation_error_max, [0.01, 0.02, 0.03])
    (o,) = p.path.orientations
    assert tuple(o.segment) == ("N1", "N2")
    assert_allclose(o.rpy, rpy, atol=1e-12)
    path = p.discretized_path()
    on_seg = np.array([np.allclose(R, Rotation.from_euler("xyz", rpy).as_matrix())
                       for R in path.rotations])
    assert on_seg.any() and not on_seg.all()           # the second segment only
    # the inverse gives the request back, and the request the same problem
    back = request_from_problem(p)
    assert back["segment_orientations"][0] is None
    assert_allclose(back["segment_orientations"][1], q, atol=1e-12)
    assert back["position_error_max"] == [0.002] * 3
    again = build_problem(back, robot)
    assert_allclose(again.discretized_path().rotations, path.rotations, atol=1e-12)
    assert_allclose(again.task.orientation_error_max, p.task.orientation_error_max)


@pytest.mark.parametrize("over, field", [
    ({"segment_orientations": [[0, 0, 0, 1]]}, "segment_orientations"),
    ({"segment_orientations": [[0, 0, 0, 1], [0, 0, float("nan"), 1]]},
     "segment_orientations[1]"),
    ({"position_error_max": [0.1, 0.2]}, "position_error_max"),
    ({"orientation_error_max": [0.1, -0.2, 0.1]}, "orientation_error_max[1]"),
])
def test_bad_orientation_or_limit_names_the_request_field(robot, over, field):
    with pytest.raises(ProblemError) as exc:
        build_problem(small_request(**over), robot)
    assert exc.value.field == field, str(exc.value)


# ------------------------------------------------------------------------ bad requests
@pytest.mark.parametrize("over, field", [
    ({"via_points": [[0, 0, float("nan")], [0, 1, 1]]}, "via_points[0]"),
    ({"via_points": [[0, 0, 1]]}, "via_points"),
    ({"via_points": [[0, 0], [1, 1]]}, "via_points"),
    ({"segments": []}, "segments"),
    ({"segments": [[0, 3]]}, "segments[0]"),
    ({"segments": [[0, -1]]}, "segments[0]"),
    ({"segments": [[0, 1.5]]}, "segments"),
    ({"start": 7}, "start"),
    ({"via_point_names": ["a", "a", "b"]}, "via_point_names"),
    ({"via_point_names": ["a"]}, "via_point_names"),
    ({"mass": -1.0}, "mass"),
    ({"mass": float("inf")}, "mass"),
    ({"spacing": float("nan"), "n_points": 0}, "spacing"),
    ({"orientation": [0, 0, float("nan"), 1]}, "orientation"),
    ({"orientation": [0, 0, 1e-12, 0]}, "orientation"),
    ({"process_wrench_min": [0, 0, 0]}, "process_wrench_min"),
    ({"process_wrench_max": [1, 1, 1, 1, 1, float("nan")]}, "process_wrench_max"),
    ({"environment": [{"kind": "cone", "dimensions": [1, 1]}]}, "environment[0].kind"),
    ({"environment": [{"kind": "sphere", "dimensions": [0.0]}]}, "environment[0].dimensions"),
    ({"environment": [{"kind": "box", "dimensions": [1, 1]}]}, "environment[0].dimensions"),
    ({"environment": [{"kind": "sphere", "dimensions": [1], "position": [0, float("nan"), 0]}]},
     "environment[0].pose.position"),
    ({"environment": [{"kind": "mesh", "vertices": [[0, 0, 0], [1, 0, 0], [0, 1, 0]],
                       "triangles": [[0, 1, 3]]}]}, "environment[0].triangles[0]"),
    ({"environment": [{"kind": "mesh", "vertices": [[0, 0, 0], [1, 0, 0], [0, 1, 0]],
                       "triangles": []}]}, "environment[0].triangles"),
    ({"environment": ["box"]}, "environment[0]"),
])
def test_bad_request_names_the_field(robot, over, field):
    with pytest.raises(ProblemError) as exc:
        build_problem(small_request(**over), robot)
    assert exc.value.field == field, str(exc.value)


def test_duplicate_segment_is_a_path_error(robot):
    with pytest.raises(PathError):
        build_problem(small_request(segments=[[0, 1], [1, 0]]), robot)


def test_wrench_bounds_min_above_max(robot):
    with pytest.raises(ProblemError, match="process_wrench_max"):
        build_problem(small_request(process_wrench_min=[40, 0, 0, 0, 0, 0],
                                    process_wrench_max=[30, 0, 0, 0, 0, 0]), robot)


def test_robot_description_errors(tmp_path):
    with pytest.raises(UnknownCaseError):
        load_robot_description(str(tmp_path / "missing.yaml"))
    f = tmp_path / "r.yaml"
    f.write_text("robot: {}\n")
    with pytest.raises(ProblemError, match="layout"):
        load_robot_description(str(f))
    with pytest.raises(FileNotAllowedError):
        load_robot_description("/etc/hostname", data_dirs=[tmp_path])


# ------------------------------------------------------------------------ file resolution
def test_bundled_cases_always_allowed():
    assert resolve_case("tubular-inner", []).configurations().n_configs == 810


def _copy_case(dst_dir, name="tubular-inner"):
    from rcdpr.model import bundled_case_path
    src = bundled_case_path(name)
    (dst_dir / src.name).write_text(src.read_text())
    path = src.with_name(f"{name}.path.yaml")
    (dst_dir / path.name).write_text(path.read_text())
    return dst_dir / src.name


def test_case_file_inside_data_dir(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    _copy_case(data)
    p = resolve_case("tubular-inner.yaml", [data])          # relative to the data dir
    assert p.configurations().n_configs == 810 and p.path is not None
    p = resolve_case(str(data / "tubular-inner.yaml"), [data])  # absolute inside
    assert p.name == "tubular-inner"


@pytest.mark.parametrize("name", ["../secret.yaml", "sub/../../secret.yaml", "/etc/passwd",
                                  "link.yaml"])
def test_path_traversal_refused(tmp_path, name):
    data = tmp_path / "data"
    (data / "sub").mkdir(parents=True)
    secret = _copy_case(tmp_path)
    os.rename(secret, tmp_path / "secret.yaml")
    os.symlink(tmp_path / "secret.yaml", data / "link.yaml")
    with pytest.raises(FileNotAllowedError):
        resolve_case(name, [data])


def test_no_data_dir_means_bundled_only(tmp_path):
    f = _copy_case(tmp_path)
    with pytest.raises(FileNotAllowedError):
        resolve_case(str(f), [])


def test_missing_file_inside_data_dir_is_unknown_case(tmp_path):
    with pytest.raises(UnknownCaseError):
        resolve_case("nope.yaml", [tmp_path])
    with pytest.raises(ProblemError):
        resolve_file("", [tmp_path])


def test_yaml_naming_a_path_file_outside_is_refused(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    f = _copy_case(data)
    outside = tmp_path / "outside.path.yaml"
    os.rename(data / "tubular-inner.path.yaml", outside)
    f.write_text(f.read_text().replace("path: tubular-inner.path.yaml", f"path: {outside}"))
    with pytest.raises(FileNotAllowedError) as exc:
        resolve_case("tubular-inner.yaml", [data])
    assert exc.value.field == "path"


# ------------------------------------------------------------------------ properties
from hypothesis import given  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_coord = st.floats(-3.0, 3.0, allow_nan=False, allow_infinity=False)
_point = st.tuples(_coord, _coord, st.floats(0.1, 3.0))


@given(p0=_point, p1=_point, radius=st.floats(0.01, 0.5))
def test_capsule_round_trip_property(robot, p0, p1, radius):
    """Any capsule p0-p1 survives problem -> ROS-terms request -> problem (to 1e-9 m)."""
    from hypothesis import assume
    assume(np.linalg.norm(np.subtract(p1, p0)) > 1e-3)
    from rcdpr.constraints.collision import segment_distance
    # the path A-B must stay outside the capsule: a path point inside an obstacle is an error
    assume(float(segment_distance(p0, p1, [0, -1, 1], [0, 1, 1])) > radius + 1e-6)
    from rcdpr.model import parse_problem
    problem = parse_problem({
        "name": "prop", **robot,
        "environment": {"objects": [{"type": "capsule", "p0": list(p0), "p1": list(p1),
                                     "radius": radius}]},
        "path": {"via_points": {"A": [0, -1, 1], "B": [0, 1, 1]}, "segments": [["A", "B"]],
                 "n_points": 5}})
    again = build_problem(request_from_problem(problem), robot)
    (a,), (b,) = problem.canonical()["environment"], again.canonical()["environment"]
    assert_allclose(b["p0"], a["p0"], atol=1e-9)
    assert_allclose(b["p1"], a["p1"], atol=1e-9)
    assert b["radius"] == a["radius"]
