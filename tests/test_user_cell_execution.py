"""A user's own cell end to end without ROS.

The robot of docs/problem-format.md (8 cables, a box and an STL column; not the paper's case):
a plan with reconfigurations → time parameterization → the set-points at a controller rate,
checked tick by tick by the same checker as the simulated winch driver
(rcdpr.execution.setpoint_check): no cable speed or acceleration above its limit, no
non-finite value, and the platform at rest at every reconfiguration. The example's path is not
fully reachable (its first points lie where no configuration is feasible), so the plan is laid
out by hand over three configurations: the limits concern the motion, not feasibility; the
checks between the points then report the violations.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from rcdpr.execution.check import check_plan
from rcdpr.execution.motion import MotionLimits, plan_motion, sample_plan
from rcdpr.execution.setpoint_check import SetpointChecker
from rcdpr.model import load_problem
from rcdpr.planning import make_steps
from test_model import doc_example

RATE = 100.0      # controller rate [Hz]


@pytest.fixture(scope="module")
def user_cell(tmp_path_factory):
    d = tmp_path_factory.mktemp("cell")
    (d / "cell.yaml").write_text(doc_example())
    trimesh.creation.cylinder(radius=0.15, height=0.8).export(d / "column.stl")
    problem = load_problem(d / "cell.yaml")
    n_p, n_c = problem.discretized_path().n_points, problem.configurations().n_configs
    assignment = np.repeat([0, n_c // 2, n_c - 1], [n_p // 3, n_p // 3, n_p - 2 * (n_p // 3)])
    return problem, {"steps": make_steps(assignment, problem.configurations())}


def test_user_cell_set_points_respect_every_limit(user_cell):
    problem, result = user_cell
    limits = MotionLimits.from_problem(problem)
    motion = plan_motion(problem, result, limits=limits)
    checker = SetpointChecker(limits.cable_speed, limits.cable_accel)
    n = 0
    for k, s in enumerate(sample_plan(motion, 1.0 / RATE)):
        for i in range(len(s.time)):
            checker.tick(s.time[i], s.length[i], s.cable_velocity[i], segment=k)
            n += 1
        # at rest at both ends of every step: reconfigurations happen between steps
        for end in (0, -1):
            assert np.abs(s.velocity[end]).max() < 1e-6
            assert np.abs(s.cable_velocity[end]).max() < 1e-6
    st = checker.stats
    assert n > 0 and st.ticks == n
    assert (st.speed_violations, st.accel_violations, st.nonfinite) == (0, 0, 0), st.events
    assert 0 < st.max_speed <= limits.cable_speed * (1 + 1e-3)


def test_user_cell_plan_checks_run(user_cell):
    problem, result = user_cell
    check = check_plan(problem, result, refine=10)
    d = check.to_dict()
    assert len(d["reconfigurations"]) == len(result["steps"]) - 1 == 2
    for r in d["reconfigurations"]:
        assert r["supported"] in (True, False)
        assert sorted(r["order"]) == sorted(set(r["order"]))
