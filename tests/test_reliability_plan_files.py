"""Plan files are parsed strictly too: ``rcdpr.io.plan_io.read_plan``.

Before, a plan YAML went through ``yaml.safe_load`` (a duplicated key kept the last value, an
alias bomb expanded without bound, deep nesting raised ``RecursionError``) and a plan JSON
through ``json.loads`` (the same for duplicate keys). Every case is now one
:class:`~rcdpr.errors.ProblemError` naming the file.
"""

import json

import pytest

from rcdpr.errors import ProblemError
from rcdpr.io.plan_io import read_plan

PLAN = {"planner": "exact", "steps": [{"first": 0, "last": 3, "config": 2, "changes": []}],
        "costs": {"mu1": 0.0}}


def test_a_plan_round_trips_in_both_formats(tmp_path):
    import yaml
    (tmp_path / "p.json").write_text(json.dumps(PLAN))
    (tmp_path / "p.yaml").write_text(yaml.safe_dump(PLAN, sort_keys=False))
    assert read_plan(tmp_path / "p.json") == PLAN == read_plan(tmp_path / "p.yaml")


@pytest.mark.parametrize("suffix, text, needle", [
    (".yaml", "planner: exact\nplanner: paper\nsteps: []\n", "duplicate key 'planner'"),
    (".json", '{"planner": "exact", "planner": "paper", "steps": []}',
     "duplicate key 'planner'"),
    (".yaml", "a: " + "[" * 5000 + "]" * 5000 + "\n", "nested deeper than 64"),
    (".json", "[" * 100000 + "]" * 100000, "nested too deeply"),
    (".yaml", "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{c}: &{c} [*{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}]\n"
        for p, c in zip("abcdefgh", "bcdefghi")), "more than 1,000,000 nodes"),
    (".json", '{"planner": ', "JSON syntax error at line 1"),
    (".yaml", "- just\n- a list\n", "a plan must be a mapping"),
])
def test_bad_plan_files_are_one_error_naming_the_file(tmp_path, suffix, text, needle):
    p = tmp_path / f"plan{suffix}"
    p.write_text(text)
    with pytest.raises(ProblemError) as info:
        read_plan(p)
    assert needle in str(info.value) and str(p) in str(info.value), str(info.value)
