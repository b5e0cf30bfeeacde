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
