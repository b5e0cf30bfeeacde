"""Bounded counts, bounded expressions and admission control by memory.

The probes of the issue (``n_points: 1e12`` spinning, ``spacing: 1e-9`` allocating without end,
4 x 60 parameter values reaching 4.8 GB, 100^6 configurations, deep expressions ending in
``RecursionError``) are each a one-line error naming the field, raised before any allocation.
"""

from __future__ import annotations

import copy
import pathlib
import time

import pytest

from rcdpr import admission, cli
from rcdpr.errors import PathError, ProblemError
from rcdpr.mapping.engine import prepare
from rcdpr.model import parse_problem
from maputil import inner_case_data
from rcdpr.model.expr import MAX_DEPTH, MAX_LENGTH, Expression, ExpressionError

CASES = pathlib.Path(__file__).resolve().parents[1] / "src" / "rcdpr" / "cases"


@pytest.fixture(scope="module")
def inner() -> dict:
    """The tubular-inner problem as data, with its path inline."""
    return inner_case_data()


def _refused(data, field, *fragments):
    t0 = time.perf_counter()
    with pytest.raises(ProblemError) as info:
        p = parse_problem(data)
        p.discretized_path()
    assert time.perf_counter() - t0 < 10.0
    assert info.value.field == field, str(info.value)
    for f in fragments:
        assert f in info.value.problem, str(info.value)
    return info.value


# --- path -----------------------------------------------------------------------------------

def test_huge_n_points_is_refused(inner):
    d = copy.deepcopy(inner)
    d["path"]["n_points"] = 10 ** 12
    _refused(d, "path.n_points", "1,000,000,000,000", f"{admission.MAX_PATH_POINTS:,}")


def test_n_points_at_the_limit_is_accepted_by_the_spec(inner):
    d = copy.deepcopy(inner)
    d["path"]["n_points"] = admission.MAX_PATH_POINTS
    parse_problem(d)  # the spec is valid; discretizing 10^6 points is allowed (not run here)


def test_tiny_spacing_is_refused_with_the_smallest_allowed(inner):
    d = copy.deepcopy(inner)
    del d["path"]["n_points"]
    d["path"]["spacing"] = 1e-9
    e = _refused(d, "path.spacing", "path points, more than the limit", "at least")
    smallest = float(e.problem.rsplit("at least ", 1)[1].split(" m")[0])
    d["path"]["spacing"] = smallest * 1.01          # just above the bound it names: accepted
    n = parse_problem(d).discretized_path().positions.shape[0]
    assert n <= admission.MAX_PATH_POINTS


def test_too_many_via_points_are_refused_before_validating_them(inner):
    d = copy.deepcopy(inner)
    d["path"]["via_points"] = {f"v{k}": [0.0, 0.0, float(k)]
                               for k in range(admission.MAX_VIA_POINTS + 1)}
    _refused(d, "path.via_points", "via points is more than the limit")


# --- layout -----------------------------------------------------------------------------------

def _params(d, counts):
    d = copy.deepcopy(d)
    names = [f"w{k + 1}" for k in range(len(counts))]
    d["layout"]["parameters"] = {n: {"values": [0.3 + 0.01 * j for j in range(c)]}
                                 for n, c in zip(names, counts)}
    d["layout"]["exit_points"] = [[names[k % len(names)], -3.0, 1.0] for k in range(8)]
    return d


def test_4x60_parameter_values_are_refused(inner):
    """The issue's 13 M configurations: refused by count, in well under a second."""
    _refused(_params(inner, [60, 60, 60, 60]), "layout.parameters", "12,960,000 configurations")


def test_100_to_the_6_configurations_are_refused(inner):
    _refused(_params(inner, [100] * 6), "layout.parameters", "1,000,000,000,000 configurations")


def test_too_many_values_of_one_parameter(inner):
    d = _params(inner, [admission.MAX_PARAMETER_VALUES + 1])
    _refused(d, "layout.parameters.w1.values", "values is more than the limit")


def test_configurations_over_the_memory_budget(inner, monkeypatch):
    monkeypatch.setenv(admission.MEMORY_ENV, "1M")
    e = _refused(_params(inner, [100, 100]), "layout.parameters", "configuration set",
                 "memory budget of 1.0 MiB", admission.MEMORY_ENV)
    assert isinstance(e, admission.AdmissionError)
    monkeypatch.setenv(admission.MEMORY_ENV, "1G")
    parse_problem(_params(inner, [100, 100]))


def test_map_over_the_memory_budget_is_refused_before_allocating(inner, monkeypatch):
    p = parse_problem(inner)                       # 810 configurations x 500 points
    monkeypatch.setenv(admission.MEMORY_ENV, "10M")
    with pytest.raises(admission.AdmissionError) as info:
        prepare(p)
    assert info.value.field == "layout.parameters"
    assert "feasibility map (810 configurations x 500 path points)" in info.value.problem
    monkeypatch.setenv(admission.MEMORY_ENV, "1G")
    prepare(p)


def test_bad_memory_budget_variable(monkeypatch):
    monkeypatch.setenv(admission.MEMORY_ENV, "lots")
    with pytest.raises(admission.AdmissionError, match=admission.MEMORY_ENV):
        admission.memory_budget()
    monkeypatch.setenv(admission.MEMORY_ENV, "2G")
    assert admission.memory_budget() == 2 * 2 ** 30
    monkeypatch.delenv(admission.MEMORY_ENV)
    assert admission.memory_budget() > 0


# --- environment ----------------------------------------------------------------------------

def test_too_many_objects_are_refused(inner):
    d = copy.deepcopy(inner)
    d["environment"] = {"objects": [{"type": "sphere", "center": [0, 0, 5], "radius": 0.1}]
                        * (admission.MAX_OBJECTS + 1)}
    _refused(d, "environment.objects", "objects is more than the limit")


# --- expressions ------------------------------------------------------------------------------

@pytest.mark.parametrize("text", [
    "-" * 100_000 + "1",              # was MemoryError in the parser
    "+".join(["1"] * 100_000),        # was RecursionError during ast construction
    "+".join(["1"] * 300),            # short enough, too deep
    "-" * (MAX_DEPTH + 5) + "v",
])
def test_deep_or_long_expressions_are_expression_errors(text):
    with pytest.raises(ExpressionError, match="too long|nested too deeply"):
        Expression(text)


def test_reasonable_expressions_still_work():
    assert float(Expression("+".join(["v"] * 20))({"v": 1.0})) == 20.0
    assert float(Expression("-" * 30 + "v")({"v": 2.0})) == 2.0
    assert len("((((v1 * 2)))) + -ls/2") < MAX_LENGTH


def test_deep_expression_over_the_cli(tmp_path, capsys):
    text = (CASES / "tubular-inner.yaml").read_text().replace(
        "    - [-w1, -ls/2, w2]   # a1", "    - [-w1, -ls/2, '" + "+".join(["w2"] * 5000) + "']")
    (tmp_path / "p.yaml").write_text(text)
    (tmp_path / "tubular-inner.path.yaml").write_text(
        (CASES / "tubular-inner.path.yaml").read_text())
    assert cli.main(["path", str(tmp_path / "p.yaml"), "--out", str(tmp_path), "--no-plot"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rcdpr path: error: layout.exit_points[0][2]: expression of")
    assert err.count("\n") == 1


def test_path_errors_of_a_problem_name_the_path_field(inner):
    d = copy.deepcopy(inner)
    d["path"]["n_points"] = 3                       # fewer than the via-point visits
    with pytest.raises(PathError) as info:
        parse_problem(d).discretized_path()
    assert info.value.field == "path.n_points"


def test_ros_request_with_many_objects_is_refused_before_converting_them():
    """(Core side) 100,000 SPHERE objects in a request were converted one by one
    (78 s) before the count was checked; now the count is checked first."""
    from rcdpr.app.requests import build_problem, load_robot_description

    req = {"via_points": [[0.0, -1.0, 1.0], [0.0, 1.0, 1.0]], "segments": [[0, 1]],
           "n_points": 20, "environment": [{"kind": "sphere", "dimensions": [0.1],
                                            "position": [1.0, 0.0, 0.5]}] * 100_000}
    t0 = time.perf_counter()
    with pytest.raises(admission.AdmissionError) as info:
        build_problem(req, load_robot_description("tubular-inner"))
    assert time.perf_counter() - t0 < 2.0
    assert info.value.field == "environment" and "100,000 objects" in info.value.problem


def test_a_process_memory_budget_overrides_the_environment(monkeypatch):
    """``set_memory_budget`` (the nodes' ``memory_budget`` parameter) wins over
    ``RCDPR_MEMORY_BUDGET``, is named in the refusal, and ``None`` restores the default."""
    from rcdpr import admission
    monkeypatch.setenv(admission.MEMORY_ENV, "8G")
    try:
        admission.set_memory_budget(2 ** 20)
        assert admission.memory_budget() == 2 ** 20
        with pytest.raises(admission.AdmissionError) as info:
            admission.check_memory("budget", 2 ** 21, "the exact planner")
        assert "1.0 MiB" in str(info.value) and "memory_budget parameter" in str(info.value)
        admission.check_memory("budget", 2 ** 19, "the exact planner")
        for bad in (0, -1, 1.5, True, "1G"):
            with pytest.raises((admission.AdmissionError, TypeError, ValueError)):
                admission.set_memory_budget(bad)
    finally:
        admission.set_memory_budget(None)
    assert admission.default_memory_budget() == 8 * 2 ** 30
    # the chosen budget, unless a hard limit (ulimit -v, a cgroup) of the test run is tighter
    assert admission.memory_budget() == min(8 * 2 ** 30, *admission.memory_budget_terms().values())
