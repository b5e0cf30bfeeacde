"""``rcdpr plan`` and ``rcdpr map`` share one map store: a second run is a
cache hit that does not call the engine, every command says where its map came from, and the
command modules import nothing heavy (the wall time of a cache hit is in ``bench/``)."""

from __future__ import annotations

import subprocess
import sys

import pytest
import yaml
from maputil import PLAN_ARGS, write_outer_case

import rcdpr.mapping.engine as engine
from rcdpr.cli import main

ARGS = PLAN_ARGS


@pytest.fixture()
def case(tmp_path):
    return write_outer_case(tmp_path)


@pytest.fixture()
def engine_calls(monkeypatch):
    """Count the calls of the map engine (the commands import it from the module at call time)."""
    calls = []
    real = engine.compute_map

    def counting(*a, **kw):
        calls.append(1)
        return real(*a, **kw)

    monkeypatch.setattr(engine, "compute_map", counting)
    return calls


def _map_line(text: str) -> str:
    lines = [ln for ln in text.splitlines() if ln.startswith("map: ") and "configurations" not in ln]
    assert len(lines) == 1, text
    return lines[0]


def test_plan_twice_is_a_cache_hit_the_second_time(tmp_path, case, capsys, engine_calls):
    cache = tmp_path / "cache"
    argv = ["plan", str(case), *ARGS, "--cache-dir", str(cache)]
    assert main(argv) == 0
    first = _map_line(capsys.readouterr().out)
    stored = sorted(cache.glob("*.h5"))
    assert len(stored) == 1 and len(engine_calls) == 1
    assert first.startswith("map: computed in ") and first.endswith(f"stored at {stored[0]}")
    mtime = stored[0].stat().st_mtime_ns

    assert main(argv) == 0                                  # the plan itself is stored
    assert _map_line(capsys.readouterr().out).startswith("map: not loaded, the plan of map ")
    assert main([*argv, "--h1", "11"]) == 0                 # another plan of the same map
    out = capsys.readouterr().out
    second = _map_line(out)
    assert second.startswith(f"map: cache hit {stored[0]} ")
    assert len(engine_calls) == 1                           # not recomputed
    assert sorted(cache.glob("*.h5")) == stored and stored[0].stat().st_mtime_ns == mtime
    assert "mu1 []" in out and "verification between the points" in out   # a full plan

    # rcdpr map reads the same store: a hit on the map rcdpr plan computed
    assert main(["map", str(case), "--cache-dir", str(cache), "--out", str(tmp_path / "o"),
                 "--no-plot", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert f"map: cache hit {stored[0]} " in out and "cache hit: yes" in out
    assert len(engine_calls) == 1


def test_the_store_comes_from_rcdpr_cache_and_no_cache_uses_none(tmp_path, case, capsys,
                                                                 monkeypatch, engine_calls):
    env_cache = tmp_path / "env-cache"
    monkeypatch.setenv("RCDPR_CACHE", str(env_cache))
    assert main(["plan", str(case), *ARGS, "--no-cache"]) == 0
    assert _map_line(capsys.readouterr().out).endswith("(map store not used)")
    assert not env_cache.exists() and len(engine_calls) == 1
    assert main(["plan", str(case), *ARGS]) == 0               # default: $RCDPR_CACHE
    line = _map_line(capsys.readouterr().out)
    (stored,) = env_cache.glob("*.h5")
    assert line.endswith(f"stored at {stored}") and len(engine_calls) == 2


def test_plan_from_a_map_file_says_so(tmp_path, case, capsys):
    out = tmp_path / "o"
    assert main(["map", str(case), "--cache-dir", str(tmp_path / "c"), "--out", str(out),
                 "--no-plot", "--quiet"]) == 0
    capsys.readouterr()
    npz = out / "tubular-outer-map.npz"
    assert main(["plan", str(case), "--map", str(npz), *ARGS]) == 0
    assert _map_line(capsys.readouterr().out) == f"map: read from file {npz}"


HEAVY = ("matplotlib", "numba", "dask", "distributed", "scipy", "networkx", "fcl", "toppra")


@pytest.mark.parametrize("statement", ["import rcdpr.cli.plan", "import rcdpr.cli.map",
                                       "import rcdpr.cli; rcdpr.cli.build_parser()"])
def test_command_modules_import_nothing_heavy(statement):
    code = (f"import sys; {statement}; "
            f"print(' '.join(m for m in {HEAVY!r} if m in sys.modules))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == [], f"{statement} imports {res.stdout.strip()}"


def test_map_cache_hit_leaves_up_to_date_files_alone(tmp_path, case, capsys):
    out = tmp_path / "o"
    argv = ["map", str(case), "--cache-dir", str(tmp_path / "c"), "--out", str(out), "--quiet"]
    npz, png = out / "tubular-outer-map.npz", out / "tubular-outer-map.png"
    assert main(argv) == 0
    assert f"wrote {npz}" in capsys.readouterr().out
    stamps = npz.stat().st_mtime_ns, png.stat().st_mtime_ns
    assert main(argv) == 0                                    # cache hit, files of that key
    text = capsys.readouterr().out
    assert f"{npz} is up to date" in text and f"{png} is up to date" in text
    assert (npz.stat().st_mtime_ns, png.stat().st_mtime_ns) == stamps
    png.unlink()                                              # a missing PNG is drawn again
    assert main(argv) == 0
    assert f"wrote {png}" in capsys.readouterr().out and png.stat().st_size > 10_000
    other = tmp_path / "other.yaml"                           # another map: another key
    data = yaml.safe_load(case.read_text())
    data["task"]["mass"] = float(data["task"]["mass"]) * 1.01
    other.write_text(yaml.safe_dump(data))
    assert main(["map", str(other), *argv[2:]]) == 0          # same --out: npz of another key
    capsys.readouterr()
    assert main(argv) == 0                                    # a cache hit, but not its files
    text = capsys.readouterr().out
    assert "cache hit: yes" in text and f"wrote {npz}" in text and f"wrote {png}" in text
    assert "is up to date" not in text
