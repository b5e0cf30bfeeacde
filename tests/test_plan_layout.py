"""rcdpr.execution.plan_layout: robot identity, plan validation, refusals, change order.

The robot id is checked to change with every robot/motor/layout field and not with the task;
the layout against the configuration set directly; the refusal of a plan made for another
robot (its exit points leave the platform without a tension distribution) by the min-norm
tensions of rcdpr.trajectory; the change list against the order a sequencing returns.
"""

import sys
import types
from dataclasses import dataclass

import numpy as np
import pytest

from rcdpr.errors import ProblemError
from rcdpr.execution import motion as M
from rcdpr.execution import plan_layout as PL
from rcdpr.model import load_problem

CASE = "tubular-inner"
CONFIGS = (380, 381, 390)          # min-norm tensions exist on the first 60 points of the path


@pytest.fixture(scope="module")
def problem():
    return load_problem(CASE)


@pytest.fixture(scope="module")
def path(problem):
    return problem.discretized_path()


def _steps(problem, n_each=5, configs=CONFIGS):
    ep = problem.configurations().exit_points(list(configs))
    return [(k * n_each, (k + 1) * n_each - 1, list(range(8)), ep[k])
            for k in range(len(configs))]


def _layout(problem, path, n_each=5, configs=CONFIGS):
    n = n_each * len(configs)
    quat = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    return PL.layout_plan(path.positions[:n], quat, _steps(problem, n_each, configs), n, 8)


# ------------------------------------------------------------------------------ identity
def test_robot_id_changes_with_the_robot_motor_and_layout_not_the_task(problem):
    rid = PL.robot_id(problem)
    assert len(rid) == 64 and rid == PL.robot_id(load_problem(CASE))
    assert rid != PL.robot_id(load_problem("tubular-outer"))
    anchors = np.array(problem.robot.anchors)
    anchors[0, 0] += 1e-3
    moved = problem.model_copy(update={"robot": problem.robot.model_copy(
        update={"anchors": anchors})})
    assert PL.robot_id(moved) != rid
    motor = problem.robot.motor.model_copy(update={"nominal_speed_rpm": 1500.0})
    slower = problem.model_copy(update={"robot": problem.robot.model_copy(
        update={"motor": motor})})
    assert PL.robot_id(slower) != rid
    heavier = problem.model_copy(update={"task": problem.task.model_copy(update={"mass": 40.0})})
    assert PL.robot_id(heavier) == rid


def test_check_robot(problem):
    PL.check_robot(PL.robot_id(problem), problem)
    for other in ("", PL.robot_id(load_problem("tubular-outer"))):
        with pytest.raises(PL.WrongRobotError) as exc:
            PL.check_robot(other, problem)
        assert exc.value.field == "plan.robot_id"


# ------------------------------------------------------------------------------ layout
def test_layout_plan_per_point(problem, path):
    lay = _layout(problem, path)
    ep = problem.configurations().exit_points(list(CONFIGS))
    assert list(lay.step) == [0] * 5 + [1] * 5 + [2] * 5
    np.testing.assert_array_equal(lay.step_exit_points, ep)
    np.testing.assert_array_equal(lay.exit_points, ep[lay.step])
    np.testing.assert_allclose(lay.rotations, np.broadcast_to(np.eye(3), (15, 3, 3)))
    assert list(lay.first) == [0, 5, 10] and list(lay.last) == [4, 9, 14]
    # cables may come in any order: they are placed by number
    steps = _steps(problem)
    f, la, cab, eps = steps[1]
    steps[1] = (f, la, cab[::-1], eps[::-1])
    quat = np.tile([0.0, 0.0, 0.0, 1.0], (15, 1))
    np.testing.assert_array_equal(
        PL.layout_plan(path.positions[:15], quat, steps, 15, 8).step_exit_points, ep)


def _bad(problem, path, what):
    steps = _steps(problem)
    pos, quat, npc = path.positions[:15].copy(), np.tile([0.0, 0.0, 0.0, 1.0], (15, 1)), 15
    if what == "empty_path":
        pos, quat = pos[:0], quat[:0]
    elif what == "no_steps":
        steps = []
    elif what == "gap":
        steps[1] = (6,) + steps[1][1:]
    elif what == "short":
        steps[2] = (10, 12) + steps[2][2:]
    elif what == "beyond":
        steps[2] = (10, 15) + steps[2][2:]
    elif what == "cables":
        steps[0] = steps[0][:2] + ([0, 1, 2, 3, 4, 5, 6, 8], steps[0][3])
    elif what == "nan_exit":
        eps = steps[1][3].copy()
        eps[0, 0] = np.nan
        steps[1] = steps[1][:3] + (eps,)
    elif what == "inf_pose":
        pos[2, 1] = np.inf
    elif what == "point_configuration":
        npc = 14
    return pos, quat, steps, npc, 8


@pytest.mark.parametrize("what, field, cls", [
    ("empty_path", "plan.path_poses", ProblemError),
    ("no_steps", "plan.steps", ProblemError),
    ("gap", "plan.steps[1]", ProblemError),
    ("short", "plan.steps", ProblemError),
    ("beyond", "plan.steps[2]", ProblemError),
    ("cables", "plan.steps[0].configuration.exit_points", ProblemError),
    ("nan_exit", "plan.steps", PL.NonFiniteSetpointError),
    ("inf_pose", "plan.path_poses", PL.NonFiniteSetpointError),
    ("point_configuration", "plan.point_configuration", ProblemError),
])
def test_layout_plan_rejects_malformed_plans(problem, path, what, field, cls):
    with pytest.raises(cls) as exc:
        PL.layout_plan(*_bad(problem, path, what))
    assert exc.value.field == field


# ------------------------------------------------------------------------------ set-points
def test_task_setpoints_sample_every_step(problem, path):
    lay = _layout(problem, path)
    lim = M.MotionLimits.from_problem(problem)
    motion, sps = PL.task_setpoints(problem, lay, lim, 0.01)
    assert len(sps) == 3 and motion.n_steps == 3
    for k, sp in enumerate(sps):
        s = sp.samples
        assert sp.tensions.shape == (len(s), 8) and np.isfinite(sp.tensions).all()
        # tensions balance the weight at the sampled poses (eq. 3), within the bounds (eq. 5)
        from rcdpr.constraints.statics import cable_geometry, wrench_matrix
        g = cable_geometry(s.exit_points, s.position, s.rotation, problem.robot.anchors)
        res = np.einsum("nij,nj->ni", wrench_matrix(g.unit, g.r), sp.tensions) \
            + problem.task.weight_wrench()
        assert np.abs(res).max() < 1e-6 * 310
        assert (sp.tensions >= problem.robot.tension_min - 1e-9).all()


def test_a_plan_for_another_robot_is_refused_before_anything_moves(problem, path):
    # the configuration indices of tubular-inner mean other exit points on tubular-outer: the
    # weight cannot be balanced there (1,232 NaN tensions in the demo)
    outer = load_problem("tubular-outer")
    n = 15
    ep = outer.configurations().exit_points(list(CONFIGS))
    steps = [(k * 5, k * 5 + 4, list(range(8)), ep[k]) for k in range(3)]
    lay = PL.layout_plan(path.positions[:n], np.tile([0.0, 0, 0, 1], (n, 1)), steps, n, 8)
    with pytest.raises(PL.NonFiniteSetpointError, match="not finite.*nothing moved") as exc:
        PL.task_setpoints(problem, lay, M.MotionLimits.from_problem(problem), 0.01)
    assert exc.value.field.startswith("plan.steps[")


# ------------------------------------------------------------------------------ changes
@dataclass(frozen=True)
class _Seq:
    order: tuple
    supported: bool = False


@pytest.fixture
def fake_sequencing(monkeypatch):
    """A test double of rcdpr.execution.sequencing returning a fixed order (test-only)."""
    calls = []
    mod = types.ModuleType("rcdpr.execution.sequencing")

    def sequence_reconfiguration(problem, pose, exit_old, exit_new, rotation=None):
        calls.append((np.array(pose), np.array(exit_old), np.array(exit_new)))
        moved = np.flatnonzero(np.abs(exit_new - exit_old).max(axis=1) > 0)
        return _Seq(order=tuple(int(c) for c in moved[::-1]))

    mod.sequence_reconfiguration = sequence_reconfiguration
    monkeypatch.setitem(sys.modules, "rcdpr.execution.sequencing", mod)
    return calls


def test_change_steps_one_cable_at_a_time_in_sequence_order(problem, path, fake_sequencing):
    lay = _layout(problem, path)
    assert PL.change_steps(problem, lay, 0) == (None, [])
    seq, changes = PL.change_steps(problem, lay, 2)
    old, new = lay.step_exit_points[1], lay.step_exit_points[2]
    pose, eo, en = fake_sequencing[-1]
    np.testing.assert_array_equal(pose, path.positions[10])          # the hand-over pose
    np.testing.assert_array_equal(eo, old)
    np.testing.assert_array_equal(en, new)
    assert [c for c, *_ in changes] == list(seq.order) and len(changes) > 0
    current = old.copy()
    for c, frm, to, after in changes:
        np.testing.assert_array_equal(frm, old[c])
        np.testing.assert_array_equal(to, new[c])
        current[c] = new[c]
        np.testing.assert_array_equal(after, current)               # only cable c moved
    np.testing.assert_array_equal(current, new)


def test_change_steps_refuses_an_incomplete_order(problem, path, monkeypatch):
    mod = types.ModuleType("rcdpr.execution.sequencing")
    mod.sequence_reconfiguration = lambda *a, **k: _Seq(order=())
    monkeypatch.setitem(sys.modules, "rcdpr.execution.sequencing", mod)
    with pytest.raises(ProblemError, match=r"^plan\.steps\[1\]: the sequence moves cables \[\]"):
        PL.change_steps(problem, _layout(problem, path), 1)
