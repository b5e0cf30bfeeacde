"""``bench/run_all.py --only``: the page keeps every other script's section and summary row."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))
import run_all  # noqa: E402


def _page(rows, sections):
    head = ("# Benchmarks\n\nintro\n\n| script | status | wall [s] |\n| --- | --- | ---: |\n"
            + "".join(f"| `{n}` | ok | {t} |\n" for n, t in rows) + "\n## Machine\n\n- cpu\n\n")
    return head + "".join(f"# `bench/{n}`\n\n{body}\n\n" for n, body in sections)


def test_only_replaces_the_scripts_it_ran_and_keeps_the_rest():
    old = _page([("bench_map.py", 41), ("bench_cli.py", 85)],
                [("bench_map.py", "map table"), ("bench_cli.py", "old cli table")])
    new = _page([("bench_cli.py", 48)], [("bench_cli.py", "new cli table")])
    got = run_all.merge_sections(old, new)
    assert "map table" in got and "new cli table" in got and "old cli table" not in got
    assert "| `bench_map.py` | ok | 41 |" in got and "| `bench_cli.py` | ok | 48 |" in got
    assert "| `bench_cli.py` | ok | 85 |" not in got
    assert got.index("# `bench/bench_map.py`") < got.index("# `bench/bench_cli.py`")
    assert got.count("## Machine") == 1 and got.startswith("# Benchmarks")
