"""``rcdpr plan CASE`` answers a repeat request from its stored plan.

The stored plan is keyed by everything the plan depends on (:mod:`rcdpr.app.plan_cache`): a hit
prints what the first run printed without the map, Step VII, the planner or the verification;
any change of the problem, the path, a setting or the code is a miss; a damaged entry is never
served; ``--no-cache`` neither reads nor writes one. The wall time is in ``bench/bench_cli.py``.
"""

from __future__ import annotations

import json
import pathlib
import shutil

import pytest
import yaml
from maputil import PLAN_ARGS, write_outer_case

import rcdpr
import rcdpr.execution.check as check_module
import rcdpr.mapping.engine as engine
import rcdpr.planning.planner as planner
from rcdpr.app import plan_cache
from rcdpr.cli import main

ARGS = PLAN_ARGS


@pytest.fixture()
def case(tmp_path):
    return write_outer_case(tmp_path)


@pytest.fixture()
def calls(monkeypatch):
    """Count the calls of the map engine, the planner and the check (imported at call time)."""
    seen = {"map": 0, "plan": 0, "check": 0}

    def counted(module, name, label):
        real = getattr(module, name)

        def wrapper(*a, **kw):
            seen[label] += 1
            return real(*a, **kw)

        monkeypatch.setattr(module, name, wrapper)

    counted(engine, "compute_map", "map")
    counted(planner, "plan", "plan")
    counted(check_module, "check_plan", "check")
    return seen


def _origin_free(text: str) -> list[str]:
    """The output without the lines that say where the map and the plan came from (and the
    time estimate of a map that is computed)."""
    return [ln for ln in text.splitlines()
            if not (ln.startswith("map: ") and "configurations" not in ln)
            and not ln.startswith(("plan: cache hit ", "estimate: "))]


def _run(argv, capsys) -> str:
    assert main(argv) == 0
    return capsys.readouterr().out


def test_a_repeat_plan_is_answered_from_the_store_with_the_same_output(tmp_path, case, capsys,
                                                                         calls):
    cache = tmp_path / "cache"
    argv = ["plan", str(case), *ARGS, "--cache-dir", str(cache)]
    first = _run(argv, capsys)
    (entry,) = (cache / "plans").glob("*.json")
    (stored_map,) = cache.glob("*.h5")
    assert calls == {"map": 1, "plan": 1, "check": 1}

    second = _run(argv, capsys)
    assert calls == {"map": 1, "plan": 1, "check": 1}           # nothing recomputed
    lines = second.splitlines()
    assert lines[0] == (f"map: not loaded, the plan of map {stored_map.stem[:12]} is stored "
                        f"(in the store at {stored_map})")
    assert lines[1].startswith(f"plan: cache hit {entry} (planned and verified ")
    assert _origin_free(second) == _origin_free(first)
    assert "mu1 [-]" in second and "verification between the points" in second

    stored_map.unlink()                                          # the plan does not need it
    third = _run(argv, capsys)
    assert f"{stored_map} no longer stored" in third.splitlines()[0]
    assert _origin_free(third) == _origin_free(first) and calls["plan"] == 1


def test_the_entry_holds_what_plan_json_holds(tmp_path, case, capsys, calls):
    cache, out = tmp_path / "cache", tmp_path / "out"
    _run(["plan", str(case), *ARGS, "--cache-dir", str(cache), "--out", str(out)], capsys)
    (entry,) = (cache / "plans").glob("*.json")
    content = json.loads(entry.read_text())["content"]
    assert content["plan"] == json.loads((out / "plan.json").read_text())
    assert content["map_key"] == next(cache.glob("*.h5")).stem
    argv = ["plan", str(case), *ARGS, "--cache-dir", str(cache), "--out", str(out)]
    files = [out / f for f in ("plan.json", "plan.yaml", "plan.png")]
    stamps = [f.stat().st_mtime_ns for f in files]
    text = _run(argv, capsys)                     # the files of this plan are there: a hit
    assert "plan: cache hit" in text and f"{files[0]}, plan.yaml and plan.png are up to date" in text
    assert calls == {"map": 1, "plan": 1, "check": 1}
    assert [f.stat().st_mtime_ns for f in files] == stamps
    for gone in (files[2], files[0]):             # a missing PNG (or plan.json) is drawn again:
        gone.unlink()                             # it needs the map, so the plan is made again
        text = _run(argv, capsys)
        assert text.startswith("map: cache hit ") and "plan: cache hit" not in text
        assert all(f.is_file() for f in files)
    assert calls == {"map": 1, "plan": 3, "check": 3}
    content = json.loads(entry.read_text())["content"]            # the entry follows the files
    assert content["plan"] == json.loads(files[0].read_text())


def _edited(case, tmp_path, edit, name):
    data = yaml.safe_load(case.read_text())
    edit(data)
    f = tmp_path / name
    f.write_text(yaml.safe_dump(data))
    return f


def _mass(data):
    data["task"]["mass"] = float(data["task"]["mass"]) * 1.01


def _via_point(tmp_path):
    def edit(data):
        spec = yaml.safe_load((tmp_path / data["path"]).read_text())
        name = next(iter(spec["via_points"]))
        spec["via_points"][name][2] += 0.01
        (tmp_path / "moved.path.yaml").write_text(yaml.safe_dump(spec))
        data["path"] = "moved.path.yaml"
    return edit


def test_every_change_of_what_the_plan_depends_on_is_a_miss(tmp_path, case, capsys, calls,
                                                            monkeypatch):
    cache = tmp_path / "cache"
    base = ["--cache-dir", str(cache)]
    _run(["plan", str(case), *ARGS, *base], capsys)
    n = calls["plan"]
    variants = [
        [str(case), *ARGS, "--h1", "11"],                              # a PlanSettings field
        [str(case), *ARGS, "--verify-refine", "5"],                    # the verification
        [str(_edited(case, tmp_path, _mass, "heavier.yaml")), *ARGS],  # the problem
        [str(_edited(case, tmp_path, _via_point(tmp_path), "moved.yaml")), *ARGS],  # path file
    ]
    for k, argv in enumerate(variants, start=1):
        text = _run(["plan", *argv, *base], capsys)
        assert "plan: cache hit" not in text and calls["plan"] == n + k, argv
    assert len(list((cache / "plans").glob("*.json"))) == 1 + len(variants)
    # the code: another source digest or another library version, another key
    monkeypatch.setattr(plan_cache, "source_digest", lambda: "another version of the code")
    text = _run(["plan", str(case), *ARGS, *base], capsys)
    assert "plan: cache hit" not in text and calls["plan"] == n + len(variants) + 1
    monkeypatch.setattr(plan_cache, "library_versions", lambda: {"scipy": "0.0"})
    text = _run(["plan", str(case), *ARGS, *base], capsys)
    assert "plan: cache hit" not in text and calls["plan"] == n + len(variants) + 2


def test_the_source_digest_follows_every_file_of_the_package(tmp_path, monkeypatch):
    pkg = tmp_path / "rcdpr"
    shutil.copytree(pathlib.Path(rcdpr.__file__).resolve().parent, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(rcdpr, "__file__", str(pkg / "__init__.py"))
    digest = plan_cache.source_digest.__wrapped__
    before = digest()
    assert digest() == before
    f = pkg / "planning" / "steps.py"
    f.write_text(f.read_text() + "\n# an edit\n")
    assert digest() != before


@pytest.mark.parametrize("damage", ["text", "truncate", "key"])
def test_a_damaged_entry_is_never_served(tmp_path, case, capsys, calls, damage):
    cache = tmp_path / "cache"
    argv = ["plan", str(case), *ARGS, "--cache-dir", str(cache)]
    first = _run(argv, capsys)
    (entry,) = (cache / "plans").glob("*.json")
    raw = entry.read_text()
    if damage == "truncate":
        entry.write_text(raw[: len(raw) // 2])
    else:
        doc = json.loads(raw)
        if damage == "text":
            doc["content"]["text"] = doc["content"]["text"].replace("mu1", "mu9")
        else:
            doc["key"] = "0" * 64
        entry.write_text(json.dumps(doc))
    again = _run(argv, capsys)
    assert "plan: cache hit" not in again and calls["plan"] == 2
    assert _origin_free(again) == _origin_free(first)
    assert "plan: cache hit" in _run(argv, capsys) and calls["plan"] == 2  # replaced: valid


def test_no_cache_neither_reads_nor_writes_a_plan(tmp_path, case, capsys, calls, monkeypatch):
    monkeypatch.setenv("RCDPR_CACHE", str(tmp_path / "env-cache"))
    _run(["plan", str(case), *ARGS], capsys)                        # stores under $RCDPR_CACHE
    assert len(list((tmp_path / "env-cache" / "plans").glob("*.json"))) == 1
    text = _run(["plan", str(case), *ARGS, "--no-cache"], capsys)
    assert "plan: cache hit" not in text and calls["plan"] == 2
    assert len(list((tmp_path / "env-cache" / "plans").glob("*.json"))) == 1


def test_a_plan_with_a_violation_is_not_stored(tmp_path, case, capsys, calls, monkeypatch):
    monkeypatch.setattr(check_module.PlanCheck, "ok", property(lambda self: False))
    cache = tmp_path / "cache"
    _run(["plan", str(case), *ARGS, "--cache-dir", str(cache), "--allow-violations"], capsys)
    assert not list(cache.glob("plans/*.json"))


def test_a_store_that_cannot_be_written_costs_one_line(tmp_path, case, capsys, monkeypatch):
    def refuse(*a, **kw):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(plan_cache, "atomic_write_text", refuse)
    assert main(["plan", str(case), *ARGS, "--quiet", "--cache-dir", str(tmp_path / "cache")]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("plan cache: not written (")
