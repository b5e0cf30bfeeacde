"""Confinement before reading, without ROS.

A problem YAML inside ``data_dirs`` may name a path file and mesh files; each is resolved and
checked against ``data_dirs`` *before* it is opened. Before the fix the path file outside was
read and its key names (``api_token``, ``db_password``) were quoted in the error, and a mesh
outside said "does not exist" or "cannot read mesh" depending on whether it existed.
"""

import os

import pytest

from rcdpr.app.requests import FileNotAllowedError, resolve_case
from test_requests import _copy_case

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


# ----------------------------------------------------------------------------- link races
# A link swapped between the confinement check and the open: the loaders resolve a
# name once and open the resolved path with O_NOFOLLOW, then check the file actually opened
# (rcdpr.model.files.read_confined). ``_before_open`` is the seam between check and open.
def _race(monkeypatch, swap):
    from rcdpr.model import files
    done = []

    def hook(path):
        if not done and swap(path):                # swapped once, for the file named
            done.append(path)
    monkeypatch.setattr(files, "_before_open", hook)
    return done


def _refused(monkeypatch, swap, case, data):
    """``resolve_case`` with ``swap`` run between check and open: "not allowed", nothing
    quoted; the error."""
    done = _race(monkeypatch, swap)
    with pytest.raises(FileNotAllowedError) as exc:
        resolve_case(case.name, [data])
    assert done
    _assert_silent(exc.value)
    return exc.value


def _secret_path_file(outside, name):
    f = outside / name
    f.write_text(SECRET)
    return f


def test_a_link_retargeted_after_the_check_still_reads_the_checked_file(dirs, monkeypatch):
    data, outside = dirs
    case = _copy_case(data)
    os.replace(data / "tubular-inner.path.yaml", data / "real.path.yaml")
    os.symlink(data / "real.path.yaml", data / "tubular-inner.path.yaml")
    secret = _secret_path_file(outside, "secrets.yaml")

    def swap(path):                               # the link now points outside
        if path.name == "real.path.yaml":
            os.remove(data / "tubular-inner.path.yaml")
            os.symlink(secret, data / "tubular-inner.path.yaml")
            return True
    done = _race(monkeypatch, swap)
    p = resolve_case(case.name, [data])
    assert done and p.path is not None and p.path_file == (data / "real.path.yaml").resolve()


@pytest.mark.parametrize("what", ["path file", "case file"])
def test_the_checked_file_replaced_by_a_link_outside_is_not_allowed(dirs, monkeypatch, what):
    data, outside = dirs
    case = _copy_case(data)
    secret = _secret_path_file(outside, "secrets.yaml")
    target = data / ("tubular-inner.path.yaml" if what == "path file" else case.name)

    def swap(path):
        if path == target.resolve():
            os.remove(target)
            os.symlink(secret, target)
            return True
    _refused(monkeypatch, swap, case, data)


def test_a_parent_directory_swapped_for_a_link_outside_is_not_allowed(dirs, monkeypatch):
    data, outside = dirs
    case = _copy_case(data)
    (data / "sub").mkdir()
    os.replace(data / "tubular-inner.path.yaml", data / "sub" / "p.path.yaml")
    case.write_text(case.read_text().replace("path: tubular-inner.path.yaml",
                                             "path: sub/p.path.yaml"))
    (outside / "sub").mkdir()
    _secret_path_file(outside / "sub", "p.path.yaml")

    def swap(path):
        if path.name == "p.path.yaml":
            os.rename(data / "sub", data / "sub-old")
            os.symlink(outside / "sub", data / "sub")
            return True
    assert _refused(monkeypatch, swap, case, data).field == "path"


def test_a_mesh_replaced_by_a_link_outside_is_not_allowed(dirs, monkeypatch):
    data, outside = dirs
    case = _copy_case(data)
    (data / "part.stl").write_text(STL)
    (outside / "part.stl").write_text(STL)
    _with_mesh(case, "part.stl")

    def swap(path):
        if path.name == "part.stl":
            os.remove(data / "part.stl")
            os.symlink(outside / "part.stl", data / "part.stl")
            return True
    assert _refused(monkeypatch, swap, case, data).field == "environment.objects[0].file"
