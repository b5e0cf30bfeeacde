"""rcdpr.execution.trajectory: cable lengths and min-norm tensions per path point of a plan.

Lengths are checked against a per-cable loop with numpy.linalg.norm; tensions against the
equilibrium of eq. 3, the bounds of eq. 5 and an independent QP (OSQP through
rcdpr.constraints.wrench.min_norm_tensions_qp); the per-point layout of a plan against the configuration
set directly.
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rcdpr.errors import ProblemError
from rcdpr.model import load_problem
from rcdpr.constraints.statics import wrench_matrix, cable_geometry
from rcdpr.execution.trajectory import cable_states, plan_trajectory
from rcdpr.constraints.wrench import min_norm_tensions_qp

CASE = "tubular-inner"


@pytest.fixture(scope="module")
def problem():
    return load_problem(CASE)


@pytest.fixture(scope="module")
def path(problem):
    return problem.discretized_path()


FEASIBLE = (380, 381, 390, 470)        # min-norm tensions exist on the first 60 path points


def _ep(problem, configs, n_each):
    cs = problem.configurations()
    return np.repeat(cs.exit_points(list(configs)), n_each, axis=0)


def test_lengths_match_a_per_cable_loop(problem, path):
    n = 40
    ep = _ep(problem, FEASIBLE, n // 4)
    rng = np.random.default_rng(0)
    pos = path.positions[:n] + rng.normal(scale=0.05, size=(n, 3))
    s = cable_states(problem, ep, pos)
    b = problem.robot.anchors
    R = problem.task.rotation
    ref = np.empty((n, problem.robot.n_cables))
    for i in range(n):
        for c in range(problem.robot.n_cables):
            ref[i, c] = np.linalg.norm(ep[i, c] - (pos[i] + R @ b[c]))
    np.testing.assert_allclose(s.lengths, ref, rtol=0, atol=1e-12)


def test_tensions_balance_the_weight_within_bounds_and_match_a_qp(problem, path):
    n = 40
    ep = _ep(problem, FEASIBLE, n // 4)
    pos = path.positions[:n]
    s = cable_states(problem, ep, pos)
    assert s.exists.all()
    g = cable_geometry(ep, pos, np.eye(3), problem.robot.anchors)
    W = wrench_matrix(g.unit, g.r)
    w_g = problem.task.weight_wrench()
    residual = np.einsum("nij,nj->ni", W, s.tensions) + w_g                 # eq. 3
    assert np.abs(residual).max() < 1e-6 * np.abs(w_g).max()
    assert (s.tensions >= problem.robot.tension_min - 1e-9).all()           # eq. 5
    assert (s.tensions <= problem.robot.tension_max + 1e-9).all()
    t_qp, ok_qp = min_norm_tensions_qp(W, w_g, problem.robot.tension_min,
                                       problem.robot.tension_max)
    assert ok_qp.all()
    np.testing.assert_allclose(np.linalg.norm(s.tensions, axis=1),
                               np.linalg.norm(t_qp, axis=1), rtol=1e-4)


def test_infeasible_pose_gives_nan_tensions_and_exists_false(problem, path):
    s = cable_states(problem, _ep(problem, [0], 1), path.positions[:1])
    # configuration 0 cannot hold the platform at the first point of the inner path
    assert not s.exists[0] and np.isnan(s.tensions[0]).all()
    assert np.isfinite(s.lengths).all()


@settings(deadline=None, max_examples=25)
@given(st.lists(st.floats(-0.3, 0.3), min_size=3, max_size=3),
       st.floats(-np.pi, np.pi))
def test_lengths_are_invariant_to_the_batch_layout(problem, path, shift, yaw):
    # the same pose in a batch of one or among others gives the same lengths
    c, s_ = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, -s_, 0], [s_, c, 0], [0, 0, 1]])
    pos = path.positions[:5] + np.asarray(shift)
    rot = np.broadcast_to(R, (5, 3, 3))
    ep = _ep(problem, [380], 5)
    batch = cable_states(problem, ep, pos, rot).lengths
    single = np.vstack([cable_states(problem, ep[i:i + 1], pos[i:i + 1],
                                     rot[i:i + 1]).lengths for i in range(5)])
    np.testing.assert_allclose(batch, single, rtol=0, atol=1e-12)


def test_plan_trajectory_lays_steps_out_per_point(problem, path):
    cs = problem.configurations()
    n = len(path.positions)
    cuts = [0, 100, 250, n]
    configs = [380, 470, 381]
    plan = {"steps": [{"first": a, "last": b - 1, "config": c}
                      for a, b, c in zip(cuts[:-1], cuts[1:], configs)]}
    tr = plan_trajectory(problem, plan)
    assert tr.configuration.shape == (n,) and tr.step.shape == (n,)
    for k, (a, b) in enumerate(zip(cuts[:-1], cuts[1:])):
        assert (tr.step[a:b] == k).all() and (tr.configuration[a:b] == configs[k]).all()
        np.testing.assert_array_equal(tr.exit_points[a:b],
                                      np.broadcast_to(cs.exit_points([configs[k]])[0],
                                                      (b - a, cs.n_cables, 3)))
    np.testing.assert_allclose(tr.positions, path.positions)
    ref = cable_states(problem, tr.exit_points, path.positions, path.rotations)
    np.testing.assert_allclose(tr.states.lengths, ref.lengths)


@pytest.mark.parametrize("steps, match", [
    ([{"first": 1, "last": 499, "config": 0}], r"plan\.steps\[0\].*expected first = 0"),
    ([{"first": 0, "last": 10, "config": 0}, {"first": 12, "last": 499, "config": 1}],
     r"plan\.steps\[1\]"),
    ([{"first": 0, "last": 10, "config": 0}], r"plan\.steps: cover points 0\.\.10"),
    ([{"first": 0, "last": 499, "config": 810}], r"configuration 810 out of range"),
    ([{"first": 0, "last": 500, "config": 0}], r"plan\.steps\[0\]"),
])
def test_plan_trajectory_rejects_bad_steps(problem, path, steps, match):
    with pytest.raises(ProblemError, match=match):
        plan_trajectory(problem, {"steps": steps}, path)


def test_plan_trajectory_needs_a_path(problem):
    no_path = problem.model_copy(update={"path": None})
    with pytest.raises(ProblemError, match=r"^path: the problem has no task path"):
        plan_trajectory(no_path, {"steps": [{"first": 0, "last": 0, "config": 0}]})


@pytest.mark.parametrize("kw, field", [
    ({"positions": np.zeros((3, 2))}, "positions"),
    ({"positions": np.zeros((0, 3)), "exit_points": np.zeros((0, 8, 3))}, "positions"),
    ({"exit_points": np.zeros((3, 7, 3))}, "exit_points"),
    ({"exit_points": np.zeros((2, 8, 3))}, "exit_points"),
    ({"rotations": np.zeros((3, 3))}, "rotations"),
    ({"positions": np.full((3, 3), np.nan)}, "positions"),
])
def test_cable_states_bad_input(problem, path, kw, field):
    args = {"exit_points": _ep(problem, [380], 3), "positions": path.positions[:3]}
    args.update(kw)
    with pytest.raises(ProblemError) as exc:
        cable_states(problem, **args)
    assert exc.value.field == field
