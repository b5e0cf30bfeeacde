"""Confinement before reading (issue 14, D4), without ROS.

A problem YAML inside ``data_dirs`` may name a path file and mesh files; each is resolved and
checked against ``data_dirs`` *before* it is opened. Before the fix the path file outside was
read and its key names (``api_token``, ``db_password``) were quoted in the error, and a mesh
outside said "does not exist" or "cannot read mesh" depending on whether it existed.
"""

import os

import pytest

from rcdpr.io.problem_request import FileNotAllowedError, resolve_case
from test_problem_request import _copy_case

SECRET = "api_token: s3cr3t-t0ken\ndb_password: hunter2\n"


@pytest.fixture
def dirs(tmp_path):
    data, outside = tmp_path / "data", tmp_path / "outside"
    data.mkdir()
    outside.mkdir()
    return data, outside


def _with_mesh(case, file):
    """Rewrite problem YAML ``case`` so that its environment is one mesh object of ``file``."""
    lines = case.read_text().splitlines(keepends=True)
    k = next(i for i, ln in enumerate(lines) if ln.startswith("environment:"))
    end = next((i for i in range(k + 1, len(lines)) if lines[i][:1] not in (" ", "\n", "#")),
               len(lines))
    case.write_text("".join(lines[:k]) + "environment:\n  objects:\n    - {type: mesh, name: "
                    f"part, file: '{file}', pose: {{position: [0, 0, 0.5]}}}}\n"
                    + "".join(lines[end:]))


def _assert_silent(exc, *forbidden):
    text = str(exc)
    assert "not allowed" in text, text
    for word in ("api_token", "db_password", "s3cr3t", "hunter2", "exist", "cannot read",
                 "triangles", "regular file", *forbidden):
        assert word not in text, (word, text)


@pytest.mark.parametrize("how", ["absolute", "relative", "symlink"])
def test_a_path_file_outside_is_not_read_and_its_keys_are_not_quoted(dirs, how, monkeypatch):
    data, outside = dirs
    case = _copy_case(data)
    secret = outside / "secrets.yaml"
    secret.write_text(SECRET)
    name = {"absolute": str(secret), "relative": "../outside/secrets.yaml",
            "symlink": "innocent.path.yaml"}[how]
    if how == "symlink":
        os.symlink(secret, data / "innocent.path.yaml")
    case.write_text(case.read_text().replace("path: tubular-inner.path.yaml", f"path: {name}"))
    opened = []
    real_read_text = type(secret).read_text

    def spy(self, *a, **k):
        opened.append(os.path.realpath(self))
        return real_read_text(self, *a, **k)

    monkeypatch.setattr(type(secret), "read_text", spy)
    with pytest.raises(FileNotAllowedError) as exc:
        resolve_case("tubular-inner.yaml", [data])
    assert exc.value.field == "path"
    _assert_silent(exc.value)
    assert str(secret) not in opened                          # refused before reading


@pytest.mark.parametrize("exists", ["missing", "regular", "random-bytes", "directory"])
def test_a_mesh_outside_is_not_allowed_whether_it_exists_or_not(dirs, exists):
    data, outside = dirs
    case = _copy_case(data)
    mesh = outside / "part.stl"
    if exists == "regular":
        mesh.write_text(STL)
    elif exists == "random-bytes":
        mesh.write_bytes(os.urandom(500))
    elif exists == "directory":
        mesh.mkdir()
    _with_mesh(case, "../outside/part.stl")
    with pytest.raises(FileNotAllowedError) as exc:
        resolve_case("tubular-inner.yaml", [data])
    assert exc.value.field == "environment.objects[0].file"
    _assert_silent(exc.value)


def test_the_message_is_the_same_for_an_existing_and_a_missing_outside_mesh(dirs):
    data, outside = dirs
    case = _copy_case(data)
    (outside / "there.stl").write_bytes(b"\x00" * 100)
    msgs = []
    for name in ("there.stl", "not-there.stl"):
        _with_mesh(case, outside / name)
        with pytest.raises(FileNotAllowedError) as exc:
            resolve_case(str(case), [data])
        msgs.append(str(exc.value).replace(name, "NAME"))
    assert msgs[0] == msgs[1], msgs


STL = ("solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n"
       "endloop\nendfacet\nendsolid x\n")


def test_files_inside_still_load(dirs):
    data, _ = dirs
    case = _copy_case(data)
    p = resolve_case("tubular-inner.yaml", [data])
    assert p.path is not None and p.path_file.parent == data.resolve()
    (data / "meshes").mkdir()
    (data / "meshes" / "part.stl").write_text(STL)
    _with_mesh(case, "meshes/part.stl")
    p = resolve_case("tubular-inner.yaml", [data])
    assert [o.type for o in p.environment.objects] == ["mesh"]
