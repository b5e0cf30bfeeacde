"""Strict parsing of the problem format (booleans, duplicate keys, YAML bounds).

Each test reproduces a probe of the issue: before the fix the input was accepted silently
(``mass: true`` read as 1 kg, the last of two duplicated keys kept) or ended in a traceback /
runaway (alias bomb, deep nesting); now it is a one-line ``ProblemError`` naming the field.
"""

from __future__ import annotations

import copy
import pathlib
import time

import pytest
import yaml
from hypothesis import given, settings, strategies as st

from rcdpr import cli
from rcdpr.errors import ProblemError
from rcdpr.model import parse_problem
from maputil import inner_case_data
from rcdpr.parsing import MAX_DEPTH, MAX_NODES, load_yaml

CASES = pathlib.Path(__file__).resolve().parents[1] / "src" / "rcdpr" / "cases"


@pytest.fixture(scope="module")
def inner() -> dict:
    """The tubular-inner problem as data, with its path inline."""
    return inner_case_data()


def _set(data: dict, dotted: str, value) -> dict:
    out = copy.deepcopy(data)
    *head, last = dotted.split(".")
    node = out
    for part in head:
        node = node[int(part)] if isinstance(node, list) else node[part]
    if isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value
    return out


# --- D6: booleans are not numbers --------------------------------------------------------------

@pytest.mark.parametrize("dotted, field", [
    ("task.mass", "task.mass"),
    ("robot.cable_diameter", "robot.cable_diameter"),
    ("robot.stiffness", "robot.stiffness"),
    ("robot.tension_safety_factor", "robot.tension_safety_factor"),
    ("task.gravity.2", "task.gravity[2]"),
    ("robot.anchors.0.1", "robot.anchors[0][1]"),
    ("layout.constants.ls", "layout.constants.ls"),
    ("layout.parameters.w1.values.0", "layout.parameters.w1.values[0]"),
    ("path.n_points", "path.n_points"),
    ("path.via_points.BL_m.0", "path.via_points.BL_m[0]"),
])
def test_a_boolean_is_not_a_number(inner, dotted, field):
    with pytest.raises(ProblemError) as info:
        parse_problem(_set(inner, dotted, True))
    assert info.value.field == field
    assert "True" in info.value.problem or "boolean" in info.value.problem


def test_mass_true_over_the_cli(tmp_path, capsys):
    """The issue's probe: ``mass: true`` in a problem file -> exit 2 naming ``task.mass``."""
    text = (CASES / "tubular-inner.yaml").read_text().replace("mass: 31.0 ", "mass: true ")
    (tmp_path / "p.yaml").write_text(text)
    (tmp_path / "tubular-inner.path.yaml").write_text(
        (CASES / "tubular-inner.path.yaml").read_text())
    assert cli.main(["path", str(tmp_path / "p.yaml"), "--out", str(tmp_path), "--no-plot"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "rcdpr path: error: task.mass: must be a number, got True (a boolean)"


# --- D6: duplicate keys --------------------------------------------------------------------------

def test_duplicate_key_names_key_and_lines():
    with pytest.raises(ProblemError) as info:
        load_yaml("name: a\nrobot: {}\nname: b\n", "p.yaml")
    assert info.value.field == "p.yaml"
    assert "duplicate key 'name'" in info.value.problem
    assert "line 3" in info.value.problem and "first at line 1" in info.value.problem


def test_duplicate_key_in_a_problem_file(tmp_path, capsys):
    text = (CASES / "tubular-inner.yaml").read_text().replace(
        "  mass: 31.0 ", "  mass: 31.0\n  mass: 1.0 ", 1)
    (tmp_path / "p.yaml").write_text(text)
    assert cli.main(["path", str(tmp_path / "p.yaml"), "--out", str(tmp_path), "--no-plot"]) == 2
    err = capsys.readouterr().err
    assert "duplicate key 'mass'" in err and err.count("\n") == 1


def test_duplicate_key_in_the_path_file(tmp_path, capsys):
    path = (CASES / "tubular-inner.path.yaml").read_text() + "n_points: 40\n"
    (tmp_path / "tubular-inner.path.yaml").write_text(path)
    (tmp_path / "p.yaml").write_text((CASES / "tubular-inner.yaml").read_text())
    assert cli.main(["path", str(tmp_path / "p.yaml"), "--out", str(tmp_path), "--no-plot"]) == 2
    assert "duplicate key 'n_points'" in capsys.readouterr().err


def test_merge_keys_may_be_overridden():
    """``<<`` merges are not duplicates: an explicit key overrides a merged one (YAML spec)."""
    assert load_yaml("x: &x {a: 1, b: 2}\ny: {<<: *x, a: 5}\n", "f") == \
        {"x": {"a": 1, "b": 2}, "y": {"a": 5, "b": 2}}


def test_the_bundled_cases_load_unchanged():
    for f in CASES.glob("*.yaml"):
        assert load_yaml(f.read_text(), str(f)) == yaml.safe_load(f.read_text())


# --- D7 / D8: YAML bounds --------------------------------------------------------------------------

def _alias_bomb(levels: int) -> str:
    """``values`` of a parameter as a ``levels``-level alias bomb (9 ** levels leaves)."""
    lines = ["l0: &l0 [0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]"]
    for k in range(1, levels):
        lines.append(f"l{k}: &l{k} [" + ", ".join([f"*l{k - 1}"] * 9) + "]")
    return "\n".join(lines) + f"\nlayout:\n  parameters:\n    w1:\n      values: *l{levels - 1}\n"


def test_alias_bomb_fails_fast():
    """The issue's 9-level bomb took 76 s and 5.9 GB before its error; now it is refused at once."""
    t0 = time.perf_counter()
    with pytest.raises(ProblemError) as info:
        load_yaml(_alias_bomb(9), "bomb.yaml")
    assert time.perf_counter() - t0 < 2.0
    assert f"more than {MAX_NODES:,} nodes" in info.value.problem


def test_small_aliases_are_fine():
    assert load_yaml(_alias_bomb(2), "f")["layout"]["parameters"]["w1"]["values"] == \
        [[0.1] * 9] * 9


def test_recursive_alias_is_an_error():
    with pytest.raises(ProblemError, match="recursive alias"):
        load_yaml("a: &a [1, *a]\n", "f")


@pytest.mark.parametrize("text", [
    "[" * 5000 + "]" * 5000,                                                    # flow
    "".join("  " * k + f"k{k}:\n" for k in range(3000)) + "  " * 3000 + "1\n",  # block
])
def test_deep_nesting_is_an_error_not_a_recursion_error(text):
    with pytest.raises(ProblemError) as info:
        load_yaml(text, "deep.yaml")
    assert f"nested deeper than {MAX_DEPTH} levels" in info.value.problem
    assert "line" in info.value.problem


def test_deep_nesting_over_the_cli(tmp_path, capsys):
    (tmp_path / "p.yaml").write_text("name: x\ndescription: " + "[" * 3000 + "]" * 3000 + "\n")
    assert cli.main(["path", str(tmp_path / "p.yaml"), "--out", str(tmp_path), "--no-plot"]) == 2
    err = capsys.readouterr().err
    assert "nested deeper" in err and err.count("\n") == 1


_scalars = st.none() | st.booleans() | st.integers(-10**6, 10**6) | \
    st.floats(allow_nan=False, allow_infinity=False) | st.text(max_size=8)
_data = st.recursive(_scalars, lambda c: st.lists(c, max_size=4) |
                     st.dictionaries(st.text(max_size=6), c, max_size=4), max_leaves=30)


@given(_data)
@settings(max_examples=150, deadline=None)
def test_load_yaml_agrees_with_safe_load(x):
    """On documents without duplicate keys and within the bounds, the strict loader reads
    exactly what ``yaml.safe_load`` reads (independent reference), block and flow style."""
    for text in (yaml.safe_dump(x), yaml.safe_dump(x, default_flow_style=True)):
        assert load_yaml(text, "f") == yaml.safe_load(text)


@given(st.dictionaries(st.from_regex(r"[a-z]{1,5}", fullmatch=True), st.integers(), min_size=1,
                       max_size=5), st.data())
@settings(max_examples=100, deadline=None)
def test_any_repeated_key_is_an_error(d, data):
    key = data.draw(st.sampled_from(sorted(d)))
    text = yaml.safe_dump(d) + yaml.safe_dump({key: 0})   # the key quoted as needed
    with pytest.raises(ProblemError, match=f"duplicate key '{key}'"):
        load_yaml(text, "f")
