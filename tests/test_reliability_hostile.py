"""Hostile cells (defect classes H6-H9, H11, H13 of the hostile-input probe; H4, the path
algorithms, is in tests/test_path.py): every input gets a one-line error naming the field or a
right answer, in bounded time and memory, and nothing is written outside ``--out``.

Each test reproduces a probe first: before the fix the input was accepted (``mass: '31'``,
``name: !!binary``, ``stiffness: 1e308`` with 0 feasible poses, a map of the wrong shape as a
cache hit), escaped ``--out`` (``name: ../../x``), hung (a FIFO), read gigabytes (a small HDF5
file declaring huge datasets) or ended in a traceback (NUL bytes, a 999-digit literal, broken
bags). Bounds are monkeypatched small so that the tests stay fast.
"""

from __future__ import annotations

import copy
import os
import pathlib

import numpy as np
import pytest
import yaml

from rcdpr import cli
from rcdpr import parsing
from rcdpr.errors import MapStoreError, ProblemError
from rcdpr.mapping.fmap import FeasibilityMap
from rcdpr.model import parse_problem
from rcdpr.model.files import check_name, file_stem, output_file
from maputil import inner_case_data


@pytest.fixture(scope="module")
def inner() -> dict:
    d = inner_case_data()
    d["path"] = dict(d["path"], n_points=40)
    return d


def _with(data: dict, section: str, key: str, value) -> dict:
    out = copy.deepcopy(data)
    if section:
        out[section][key] = value
    else:
        out[key] = value
    return out


def _error(data) -> ProblemError:
    with pytest.raises(ProblemError) as e:
        parse_problem(data)
    return e.value


def _cli(argv, capsys) -> tuple[int, list[str]]:
    rc = cli.main(argv)
    err = [x for x in capsys.readouterr().err.splitlines() if x.strip()]
    return rc, err


# ------------------------------------------------------------------ H6: writes escape --out
@pytest.mark.parametrize("name", ["../../x", "/tmp/abs/x", "a/b", "..", ".hidden", "x" * 101,
                                  "a\0b", "a\nb", ""])
def test_names_that_cannot_name_an_output_file_are_refused(inner, name):
    e = _error(_with(inner, "", "name", name))
    assert e.field == "name"


def test_cli_path_and_map_write_nothing_outside_out(inner, tmp_path, capsys):
    for name in ("../../escaped", str(tmp_path / "abs" / "escaped")):
        f = tmp_path / "case.yaml"
        f.write_text(yaml.safe_dump(_with(inner, "", "name", name)))
        for argv in (["path", str(f), "--out", str(tmp_path / "o" / "p"), "--no-plot"],
                     ["map", str(f), "--no-cache", "--quiet", "--out", str(tmp_path / "o" / "p"),
                      "--no-plot"]):
            rc, err = _cli(argv, capsys)
            assert rc == 2 and len(err) == 1 and "error: name:" in err[0]
    written = [p for p in tmp_path.rglob("*") if p.is_file() and p.name != "case.yaml"]
    assert written == []


def test_output_file_and_file_stem():
    assert output_file("/o", "a.json") == pathlib.Path("/o/a.json")
    for bad in ("../a", "a/b", "/abs", "..", "a\0b", "x" * 300):
        with pytest.raises(ProblemError, match="task_id"):
            output_file("/o", bad, "task_id")
    assert file_stem("../../x") == "_._.._x" and file_stem("") == "task"
    long = file_stem("t" * 5000)
    assert len(long) == 100 and long != file_stem("t" * 4999)
    assert "/" not in file_stem("a/b\0c") and check_name("tubular-outer") == "tubular-outer"


# ------------------------------------------------------------------ H7: plausibility bounds
@pytest.mark.parametrize("section,key,value,field", [
    ("robot", "stiffness", 1e308, "robot.stiffness"),
    ("robot", "stiffness", 1e160, "robot.stiffness"),
    ("robot", "tension_min", 1e300, "robot.tension_min"),
    ("task", "mass", 1e308, "task.mass"),
    ("task", "gravity", [0.0, 0.0, -1e300], "task.gravity[2]"),
    ("task", "process_wrench_max", [1e300, 30.0, 0.0, 0.0, 0.0, 0.0], "task.process_wrench_max[0]"),
])
def test_implausible_physics_refused_naming_the_field(inner, section, key, value, field):
    e = _error(_with(inner, section, key, value))
    assert e.field.startswith(field) and "plausible" in e.problem


def test_weighted_objectives_are_normalized():
    from rcdpr.planning.costs import parse_objective
    a = parse_objective("weighted:mu1=1e308,mu4=1e308")
    b = parse_objective("weighted:mu1=1e200,mu4=1e200")
    assert a.weights == b.weights == (1.0, 1.0)
    assert parse_objective("weighted:mu1=1,mu4=0.01").weights == (1.0, 0.01)
    with pytest.raises(ProblemError, match="cost: every weight"):
        parse_objective("weighted:mu1=0,mu4=0")


def _small_map(shape, key=None):
    return FeasibilityMap(**{n: np.zeros(shape, dtype=t) for n, t in FeasibilityMap.FIELDS.items()},
                          key=key, meta={})


def test_stored_map_of_the_wrong_shape_is_not_a_cache_hit(tmp_path):
    from rcdpr.mapping.store import MapStore
    store, key = MapStore(tmp_path), "a" * 64
    store.save(_small_map((7, 3), key), key)
    assert store.load(key, shape=(8, 3)) is None           # checksums right, shape wrong
    assert not store.file_for(key).exists()
    store.save(_small_map((7, 3), key), key)
    assert store.load(key, shape=(7, 3)) is not None


def test_plan_map_file_is_checked_against_the_case(inner, tmp_path, capsys):
    from rcdpr.io.plan_io import save_map
    f = tmp_path / "case.yaml"
    f.write_text(yaml.safe_dump(inner))
    save_map(tmp_path / "m.npz", _small_map((7, 3)))
    rc, err = _cli(["plan", str(f), "--map", str(tmp_path / "m.npz")], capsys)
    assert rc == 2 and len(err) == 1 and "error: map: the map is 7 configurations x 3" in err[0]


def test_map_file_headers_checked_before_reading(tmp_path):
    from rcdpr.io.plan_io import load_map
    arrays = {n: np.zeros((4, 3), dtype=t) for n, t in FeasibilityMap.FIELDS.items()}
    arrays["feasible"] = np.zeros((4, 3), dtype=np.float64)       # wrong dtype
    np.savez(tmp_path / "d.npz", **arrays)
    with pytest.raises(ProblemError, match="map.feasible"):
        load_map(tmp_path / "d.npz")
    arrays["feasible"] = np.zeros((2 ** 16, 64), dtype=bool)      # 4 MiB of zeros: ~4 KB
    np.savez_compressed(tmp_path / "z.npz", **arrays)
    with pytest.raises(ProblemError, match="inflate|shape"):
        load_map(tmp_path / "z.npz")


# ------------------------------------------------------------------ H8: map store
def test_non_regular_files_at_store_paths_are_refused(tmp_path):
    from rcdpr.mapping.store import MapStore
    store, key = MapStore(tmp_path), "b" * 64
    os.mkfifo(store.file_for(key))                       # opening it would block forever
    with pytest.raises(MapStoreError, match="is a FIFO"):
        store.load(key)
    with pytest.raises(MapStoreError, match="is a FIFO"):
        store.save(_small_map((2, 2), key), key)
    store.file_for(key).unlink()
    store.file_for(key).mkdir()
    with pytest.raises(MapStoreError, match="is a directory"):
        store.load(key)


def test_declared_sizes_bounded_before_reading(tmp_path):
    import h5py
    from rcdpr.mapping.store import FORMAT, MapStore
    store, key = MapStore(tmp_path), "c" * 64
    with h5py.File(store.file_for(key), "w") as h:
        h.attrs.update(format=FORMAT, key=key, complete=True, meta="{}", crc32_meta=0)
        for n, t in FeasibilityMap.FIELDS.items():
            h.create_dataset(n, shape=(2000, 1000), dtype=t)   # declared, never written
            h.attrs[f"crc32_{n}"] = 0
    assert store.file_for(key).stat().st_size < 100_000
    import tracemalloc
    tracemalloc.start()
    try:
        assert store.load(key, quiet=True) is None
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 10e6                                   # the 52 MB were never allocated


# ------------------------------------------------------------------ H9: YAML bounds
def test_yaml_file_size_bound(tmp_path, monkeypatch):
    monkeypatch.setattr(parsing, "MAX_YAML_BYTES", 1000)
    f = tmp_path / "big.yaml"
    f.write_text("a: 1\n# " + "x" * 2000 + "\n")
    with pytest.raises(ProblemError, match="more than the limit of 1,000"):
        parsing.read_yaml_file(f)


def test_yaml_node_and_time_bounds_stop_composition_early(monkeypatch):
    text = "a: [" + "1," * 20000 + "1]\n"
    with pytest.raises(ProblemError, match="took more than 0 s"):
        parsing.load_yaml(text, "t.yaml", seconds=0)
    monkeypatch.setattr(parsing, "MAX_NODES", 5000)
    with pytest.raises(ProblemError, match="more than 5,000 nodes"):
        parsing.load_yaml(text, "t.yaml")


def test_fifo_and_proc_files(tmp_path):
    os.mkfifo(tmp_path / "f.yaml")
    with pytest.raises(ProblemError, match="not a regular file"):
        parsing.read_yaml_file(tmp_path / "f.yaml")
    if os.path.exists("/proc/self/environ"):
        with pytest.raises(ProblemError, match="control character"):
            parsing.read_yaml_file("/proc/self/environ")


# ------------------------------------------------------------------ H11: tracebacks
@pytest.mark.parametrize("char", ["\0", "\a", "\x1b"])
def test_control_characters_refused_with_the_line(char):
    with pytest.raises(ProblemError, match="control character .* at line 3, column 5"):
        parsing.load_yaml(f"a: 1\nb: 2\nc: x{char}y\n", "t.yaml")


def test_huge_integer_literal_in_an_expression(inner):
    d = copy.deepcopy(inner)
    d["layout"]["exit_points"][0] = ["-w1", "-ls/2", "w2+" + "9" * 996]
    e = _error(d)
    assert e.field == "layout.exit_points[0][2]" and "beyond the float range" in e.problem


@pytest.fixture(scope="module")
def good_bag(tmp_path_factory):
    from test_bag import _write_task
    b = tmp_path_factory.mktemp("bags") / "ok"
    _write_task(b)
    return b


def _broken(good, dst, mcap=None, meta=None, drop_mcap=False, drop_meta=False, fifo=False):
    import shutil
    shutil.copytree(good, dst)
    m = next(dst.glob("*.mcap"))
    if drop_mcap or fifo:
        m.unlink()
        if fifo:
            os.mkfifo(m)
    elif mcap is not None:
        m.write_bytes(mcap(m.read_bytes()))
    if drop_meta:
        (dst / "metadata.yaml").unlink()
    elif meta is not None:
        (dst / "metadata.yaml").write_bytes(meta)
    return dst


@pytest.mark.parametrize("kind", ["truncated", "truncated_incomplete", "zeroed",
                                  "zeroed_incomplete", "missing_mcap", "meta_garbage",
                                  "meta_list", "fifo", "empty_mcap"])
def test_report_on_a_broken_bag_is_one_line(good_bag, tmp_path, capsys, kind):
    def half(b):
        return (b[: len(b) // 2])
    def zero(b):
        return (bytes(len(b)))
    kw = {"truncated": dict(mcap=half), "truncated_incomplete": dict(mcap=half, drop_meta=True),
          "zeroed": dict(mcap=zero), "zeroed_incomplete": dict(mcap=zero, drop_meta=True),
          "missing_mcap": dict(drop_mcap=True), "meta_garbage": dict(meta=bytes(range(256))),
          "meta_list": dict(meta=b"- 1\n- 2\n"), "fifo": dict(fifo=True),
          "empty_mcap": dict(mcap=lambda b: b"")}[kind]
    bag = _broken(good_bag, tmp_path / "b", **kw)
    rc, err = _cli(["report", str(bag), "--out", str(tmp_path / "o")], capsys)
    if kind == "truncated_incomplete":      # a killed recorder: the messages before the cut
        assert rc == 0 and err == []        # are reported (marked incomplete)
        return
    assert rc == 2 and len(err) == 1 and err[0].startswith("rcdpr report: error: BAG:")
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


# ------------------------------------------------------------------ H13: lax parsing
def test_numbers_given_as_text_are_refused(inner):
    e = _error(_with(inner, "task", "mass", "31"))
    assert e.field == "task.mass" and "a text" in e.problem
    e = _error(_with(inner, "robot", "cable_diameter", "0.004"))
    assert e.field == "robot.cable_diameter"


def test_binary_name_is_refused(inner):
    text = yaml.safe_dump(inner).replace("name: tubular-inner", "name: !!binary aGVsbG8=")
    with pytest.raises(ProblemError) as e:
        parse_problem(text)
    assert e.value.field == "name" and "bytes" in e.value.problem


def test_plan_files_stay_inside_their_directory(tmp_path):
    from rcdpr.io.plan_io import write_plan
    with pytest.raises(ProblemError, match="stem"):
        write_plan(None, tmp_path / "o", stem="../escaped")
    assert not (tmp_path / "escaped.json").exists()


def test_resume_chunk_of_another_shape_is_discarded_before_inflating(tmp_path):
    from rcdpr.mapping.store import MapStore
    store, key = MapStore(tmp_path), "d" * 64
    store.work_dir(key).mkdir(parents=True)
    big = {n: np.zeros((4096, 512), dtype=t) for n, t in FeasibilityMap.FIELDS.items()}
    np.savez_compressed(store.work_dir(key) / "c0-2.npz", **big)     # 54 MB inflated, ~60 KB
    import tracemalloc
    tracemalloc.start()
    try:
        assert store.load_chunk(key, 0, 2, 5) is None
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 5e6 and store.finished_chunks(key) == []
