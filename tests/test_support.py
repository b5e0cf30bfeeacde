"""rcdpr.execution.support: the nearest verified support, the detour to it and back.

The chosen detour is re-checked at 1 mm with the map's kernels and its capacity margins
against the plain-numpy reference; a support whose detour leaves the wrench-feasible workspace
is rejected with the constraint named; the runs are rest-to-rest within the limits, with the
old exit points out and the new ones back.
"""

import numpy as np
import pytest

from rcdpr.constraints import statics, wrench
from rcdpr.constraints.evaluate import ConstraintSettings, evaluate_poses
from rcdpr.errors import ProblemError
from rcdpr.execution import motion as M
from rcdpr.execution import plan_layout as PL
from rcdpr.execution.support import plan_support
from rcdpr.model import load_problem

CONFIGS = (380, 381, 390)
#: the test plan's hand-over poses are not all collision-free (it is laid out by hand): only
#: the wrench feasibility is enforced here
WRENCH = ConstraintSettings(("wrench_feasibility",))


@pytest.fixture(scope="module")
def cell():
    problem = load_problem("tubular-inner")
    path = problem.discretized_path()
    ep = problem.configurations().exit_points(list(CONFIGS))
    steps = [(k * 5, (k + 1) * 5 - 1, list(range(8)), ep[k]) for k in range(3)]
    lay = PL.layout_plan(path.positions[:15], np.tile([0, 0, 0, 1.0], (15, 1)), steps, 15, 8)
    return problem, lay, M.MotionLimits.from_problem(problem)


def test_nearest_verified_support_and_the_runs(cell):
    problem, lay, lim = cell
    q = lay.positions[5]
    far, near, bad = q + [0.0, 0.0, -0.6], q + [0.0, 0.0, -0.3], q + [0.0, 0.0, -2.0]
    d = plan_support(problem, lay, 1, CONFIGS[:2], [far, bad, near], lim, 0.01,
                     settings=WRENCH)
    assert np.allclose(d.support, near) and np.allclose(d.pose, near) and d.rejected == []
    for run, a, b, ep in ((d.approach, q, near, lay.step_exit_points[0]),
                          (d.back, near, q, lay.step_exit_points[1])):
        assert np.allclose(run.position[0], a) and np.allclose(run.position[-1], b)
        assert np.abs(run.velocity[[0, -1]]).max() == 0.0             # rest to rest
        assert np.linalg.norm(run.velocity, axis=1).max() <= lim.platform_speed * (1 + 1e-6)
        assert np.abs(run.cable_velocity).max() <= lim.cable_speed * (1 + 1e-3)
        assert np.allclose(run.exit_points[0], ep) and np.all(run.path_index == 5)
        # lengths are the kinematics of the old / new exit points all the way
        g = statics.cable_geometry(run.exit_points, run.position, run.rotation,
                                   problem.robot.anchors)
        assert np.allclose(run.length, g.length)
    assert d.duration == pytest.approx(d.approach.time[-1] + d.back.time[-1])
    # independent re-check at 1 mm: the kernels and the reference capacity margin
    for config, a, b in ((CONFIGS[0], q, near), (CONFIGS[1], near, q)):
        f = np.linspace(0, 1, int(np.linalg.norm(b - a) / 1e-3) + 1)[:, None]
        pos = a + f * (b - a)
        ev = evaluate_poses(problem, np.full(len(pos), config), pos, settings=WRENCH)
        assert ev.feasible.all()
        exits = np.broadcast_to(problem.configurations().exit_points([config])[0],
                                (5, 8, 3))
        sel = pos[:: max(1, len(pos) // 4)][:5]
        g = statics.cable_geometry(exits[:len(sel)], sel, np.eye(3), problem.robot.anchors)
        W = statics.wrench_matrix(g.unit, g.r)
        ref = [wrench.capacity_margin_reference(w, problem.robot.tension_min,
                                                problem.robot.tension_max,
                                                problem.task.required_wrench_vertices(),
                                                problem.robot.radius_of_gyration) for w in W]
        assert min(ref) > 0


def test_a_support_outside_the_workspace_is_rejected_with_the_reason(cell):
    problem, lay, lim = cell
    q = lay.positions[5]
    d = plan_support(problem, lay, 1, CONFIGS[:2], [q + [0.0, 0.0, -2.0]], lim, 0.01,
                     settings=WRENCH)
    assert d.support is None and d.approach is None and np.allclose(d.pose, q)
    ((where, why),) = d.rejected
    assert "wrench_feasibility violated" in why and "configuration 380" in why


def test_no_support_declared_and_bad_input(cell):
    problem, lay, lim = cell
    d = plan_support(problem, lay, 2, CONFIGS[1:], [], lim, 0.01, settings=WRENCH)
    assert d.support is None and d.rejected == [] and d.duration == 0.0
    with pytest.raises(ProblemError, match="supports"):
        plan_support(problem, lay, 1, CONFIGS[:2], [[np.nan, 0, 0]], lim, 0.01)
    with pytest.raises(ProblemError, match="k"):
        plan_support(problem, lay, 0, CONFIGS[:2], [], lim, 0.01)
