"""Small problems shared by the tests (map engine, map store, reliability)."""

from __future__ import annotations

import types

import yaml

from rcdpr.mapping.fmap import FeasibilityMap
from rcdpr.model import bundled_case_path

#: The arrays of a FeasibilityMap, in the order of the npz files and the store.
FIELDS = tuple(FeasibilityMap.FIELDS)


def outer_case_data(values: dict):
    """The bundled outer case as a YAML mapping with the given design-parameter value sets.

    Returns ``(data, source_path)`` for :func:`rcdpr.model.parse_problem`.
    """
    src = bundled_case_path("tubular-outer")
    data = yaml.safe_load(src.read_text())
    for k, v in values.items():
        data["layout"]["parameters"][k]["values"] = v
    return data, src


#: 135 configurations of the bundled outer case that have a plan with :data:`PLAN_ARGS`.
PLAN_VALUES = {"v1": [-2.1, -1.35, 1.1], "v2": [0.1, 2.4, 3.15], "v3": [-1.1, 1.1, 2.1],
               "v4": [0.6, 0.85, 1.9, 2.65, 2.9]}
PLAN_ARGS = ["--planner", "exact", "--h1", "10", "--h2", "0.05"]


def write_outer_case(directory, values=PLAN_VALUES, extra_objects=()):
    """The outer case with ``values`` (and ``extra_objects``) as ``directory/case.yaml``, its
    path file copied beside it; returns the YAML's path."""
    import shutil

    data, src = outer_case_data(values)
    data["environment"]["objects"] += list(extra_objects)
    shutil.copy(src.parent / data["path"], directory / data["path"])
    f = directory / "case.yaml"
    f.write_text(yaml.safe_dump(data))
    return f


def sub_path(problem, step):
    """Every ``step``-th point of the problem's discretized path."""
    full = problem.discretized_path()
    return types.SimpleNamespace(positions=full.positions[::step].copy(),
                                 rotations=full.rotations[::step].copy())


def inner_case_data() -> dict:
    """The bundled tubular-inner problem as a YAML mapping, with its path file inline."""
    src = bundled_case_path("tubular-inner")
    data = yaml.safe_load(src.read_text())
    data["path"] = yaml.safe_load(src.with_name("tubular-inner.path.yaml").read_text())
    return data
