"""Test helper: small ReconfigurationPlan messages for tubular-inner, built without a planner."""

import functools

import numpy as np
from geometry_msgs.msg import Point, Pose
from rcdpr.execution.plan_layout import robot_id
from rcdpr.model import load_problem
from rcdpr.path import build_path
from rcdpr_msgs.msg import (Configuration, ExitPoint, ExitPointChange, ReconfigurationPlan,
                            ReconfigurationStep)

CASE = 'tubular-inner'
# wrench feasible (a min-norm tension distribution exists) on the first 60 path points;
# consecutive ones differ in 4 or 8 exit points
CONFIGS = (380, 381, 390, 470, 479, 398)


def _pt(p):
    return Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))


@functools.lru_cache(maxsize=4)
def _case(case):
    problem = load_problem(case)
    return problem, build_path(problem.path, problem.task.rotation)


def make_plan(task_id='t', n_steps=3, points_per_step=5, case=CASE) -> ReconfigurationPlan:
    """A plan over the first ``n_steps * points_per_step`` points of the case's path."""
    problem, path = _case(case)
    cs = problem.configurations()
    n = n_steps * points_per_step
    configs = [CONFIGS[k % len(CONFIGS)] for k in range(n_steps)]
    ep = cs.exit_points(configs)
    plan = ReconfigurationPlan()
    plan.header.frame_id = 'world'
    plan.task_id, plan.map_id, plan.objective, plan.planner = task_id, 'test', 'mu1', 'paper'
    plan.robot_id = robot_id(problem)
    for i in range(n):
        pose = Pose()
        pose.position = _pt(path.positions[i])
        pose.orientation.w = 1.0
        plan.path_poses.append(pose)
        plan.point_configuration.append(configs[i // points_per_step])
    for k in range(n_steps):
        st = ReconfigurationStep(first_point=k * points_per_step,
                                 last_point=(k + 1) * points_per_step - 1)
        params = cs.parameters(configs[k])
        st.configuration = Configuration(
            index=configs[k], parameter_names=list(params),
            parameter_values=[float(v) for v in params.values()],
            exit_points=[ExitPoint(cable=i, position=_pt(ep[k, i]))
                         for i in range(cs.n_cables)])
        if k:
            moved = np.flatnonzero(np.abs(ep[k] - ep[k - 1]).max(axis=1) > 1e-9)
            st.changes = [ExitPointChange(cable=int(i), from_position=_pt(ep[k - 1, i]),
                                          to_position=_pt(ep[k, i])) for i in moved]
        plan.steps.append(st)
    plan.n_reconfigurations = n_steps - 1
    plan.mu1 = float(sum(len(s.changes) for s in plan.steps))
    return plan
