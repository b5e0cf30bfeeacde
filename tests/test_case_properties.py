"""Properties of the bundled outer layout that the paper's parametrization implies (eqs. 33-40).

* v2 = v4 puts two cables on one exit point (a1 = a2, ...): they touch there, so the cable
  interference of eq. 7 fails at every pose.
* v1 >= v3 makes the cables of the two x-sides cross (v1 = v3: a1 = a7 coincide): interference
  at every pose as well.
* v1 = v3 and v2 = v4 collapse the exit points onto two points: rank W = 5, capacity margin
  -inf (documented convention), never NaN.
Checked on a seeded sample of such configurations at points spread over the outer path,
through the same evaluate_poses the map engine is tested against.
"""

import numpy as np
import pytest

from rcdpr.constraints.evaluate import evaluate_poses
from rcdpr.model import load_problem
from rcdpr.path import build_path


@pytest.fixture(scope="module")
def outer():
    problem = load_problem("tubular-outer")
    path = build_path(problem.path, problem.task.rotation)
    return problem, path, problem.configurations().parameter_array()


def _sample(problem, path, configs, rng, n_points=15):
    pts = rng.choice(path.n_points, n_points, replace=False)
    j = np.repeat(configs, n_points)
    i = np.tile(pts, len(configs))
    return evaluate_poses(problem, j, path.positions[i], path.rotations[i])


def test_shared_or_crossing_exit_points_interfere_everywhere(outer):
    problem, path, p = outer
    rng = np.random.default_rng(3)
    bad = np.flatnonzero((p[:, 0] >= p[:, 2]) | (p[:, 1] == p[:, 3]))
    assert len(bad) == 14400 - 10 * 9 // 2 * 12 * 11   # all but v1 < v3 and v2 != v4
    ev = _sample(problem, path, rng.choice(bad, 120, replace=False), rng)
    assert ev.cable_interference.all()
    assert not ev.feasible.any()
    assert not np.isnan(ev.capacity_margin).any()


def test_rank_deficient_layout_is_minus_inf(outer):
    problem, path, p = outer
    rng = np.random.default_rng(4)
    collapsed = np.flatnonzero((p[:, 0] == p[:, 2]) & (p[:, 1] == p[:, 3]))
    assert len(collapsed) == 10 * 12
    ev = _sample(problem, path, rng.choice(collapsed, 30, replace=False), rng)
    assert np.all(ev.capacity_margin == -np.inf)
    assert not ev.wrench_feasible.any() and not ev.feasible.any()
