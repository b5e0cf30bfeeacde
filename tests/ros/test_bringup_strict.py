"""``rcdpr bringup --params FILE`` reads the parameter file strictly.

Before, ``rcdpr_planner.bringup.read_params`` used ``yaml.safe_load``: a node section or a
parameter given twice kept the last value silently, and an alias bomb expanded without bound.
"""

import pytest

from rcdpr.errors import ProblemError

pytestmark = pytest.mark.ros

GOOD = "planner_node:\n  ros__parameters:\n    num_threads: 8\n"


@pytest.mark.parametrize("text, needle", [
    (GOOD + "planner_node:\n  ros__parameters:\n    num_threads: 2\n",
     "duplicate key 'planner_node'"),
    ("planner_node:\n  ros__parameters:\n    num_threads: 8\n    num_threads: 2\n",
     "duplicate key 'num_threads'"),
    ("a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{c}: &{c} [*{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}]\n"
        for p, c in zip("abcdefgh", "bcdefghi")), "more than 1,000,000 nodes"),
    ("planner_node: {ros__parameters: {a: " + "[" * 500 + "]" * 500 + "}}\n",
     "nested deeper than 64"),
    ("planner_node: [\n", "YAML syntax error"),
])
def test_bad_params_files_are_one_error(tmp_path, text, needle):
    from rcdpr_planner.bringup import read_params
    p = tmp_path / "params.yaml"
    p.write_text(text)
    with pytest.raises(ProblemError) as info:
        read_params(p)
    assert info.value.field == "--params" and needle in str(info.value) \
        and str(p) in str(info.value), str(info.value)
    p.write_text(GOOD)
    assert read_params(p) == {"planner_node": {"ros__parameters": {"num_threads": 8}}}
