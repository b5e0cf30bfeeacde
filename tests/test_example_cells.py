"""The shared example cells (examples/cells/) load and have the sizes their README states."""

from __future__ import annotations

import pathlib
import runpy

import numpy as np
import pytest
import trimesh

from rcdpr.model import load_problem

CELLS = pathlib.Path(__file__).resolve().parents[1] / "examples" / "cells"


@pytest.mark.parametrize("name, m, n_configs, n_points", [
    ("cell12/cell12.yaml", 12, 540, 245),
    ("ring16/ring16.yaml", 16, 16, 200),
])
def test_example_cell_loads(name, m, n_configs, n_points):
    p = load_problem(CELLS / name)
    assert p.robot.n_cables == m
    cs = p.configurations()
    assert cs.n_configs == n_configs
    assert p.discretized_path().n_points == n_points  # every path point outside the obstacles
    exits = cs.exit_points(np.arange(n_configs))
    assert exits.shape == (n_configs, m, 3) and np.all(np.isfinite(exits))


def test_cell12_machine_is_the_generators_closed_l_prism():
    stl = trimesh.load(CELLS / "cell12" / "machine.stl")
    assert stl.is_watertight and stl.is_volume
    made = runpy.run_path(str(CELLS / "cell12" / "make_machine_stl.py"))["machine_mesh"]()
    assert np.isclose(stl.volume, made.volume) and np.allclose(stl.bounds, made.bounds)
    assert np.isclose(stl.volume, 1.6 * 0.7 * 1.0 + 0.5 * 0.5 * 1.0)  # bed + column above it
