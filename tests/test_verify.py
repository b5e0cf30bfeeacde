"""Tests of the verification between path points and of check_plan.

* An obstacle placed on a cable between two feasible path points is found at the right
  interval and fraction (and missed when only the path points are checked).
* Agreement with :func:`rcdpr.constraints.evaluate.evaluate_poses` called pose by pose on every sample.
* A plan whose interior is known feasible (its 10x samples are points of the finer bundled
  path, all feasible there) gives no violation, and its worst margin is the minimum over them.
"""

from __future__ import annotations

import json
import types

import numpy as np
import pytest
import yaml

from rcdpr.errors import PlanningError, ProblemError
from rcdpr.constraints.evaluate import evaluate_poses
from rcdpr.mapping.fmap import CONSTRAINT_BITS
from rcdpr.model import bundled_case_path, load_problem, parse_problem
from rcdpr.execution.check import check_plan
from rcdpr.planning.verify import PlanViolationError, sample_plan, verify_between_points

#: Feasible on points 39..130 of the bundled outer path (evaluate_poses), which hold the straight,
#: uniformly spaced leg 66..96 (spacing 0.1163 m); infeasible at 30..38.
C719 = 719


@pytest.fixture(scope="module")
def outer():
    return load_problem("tubular-outer")


@pytest.fixture(scope="module")
def full_path(outer):
    return outer.discretized_path()


def sub(path, idx):
    idx = np.asarray(idx)
    return types.SimpleNamespace(positions=path.positions[idx].copy(),
                                 rotations=path.rotations[idx].copy())


def one_step(n, config):
    return {"steps": [{"first": 0, "last": n - 1, "config": config}]}


def test_interior_known_feasible_gives_no_violation(outer, full_path):
    """Coarse path = every 10th point of the straight, uniformly spaced run 70..90: its 10x
    samples are exactly the fine path points, where C719 is feasible."""
    fine = np.arange(70, 91)
    ev = evaluate_poses(outer, np.full(fine.size, C719), full_path.positions[fine])
    assert ev.feasible.all()
    coarse = sub(full_path, fine[::10])
    s = sample_plan(outer, one_step(3, C719), coarse, 10)
    expect = np.concatenate([fine[10 * i: 10 * i + 11] for i in range(2)])
    np.testing.assert_allclose(s["positions"], full_path.positions[expect], atol=1e-9)
    v = verify_between_points(outer, one_step(3, C719), coarse)
    assert v.ok and v.violations == () and v.n_samples == 22
    assert v.worst_margin == pytest.approx(ev.capacity_margin.min(), rel=1e-9)
    k = int(np.argmin(ev.capacity_margin))
    w = v.worst_margin_at
    assert np.allclose(w.position, full_path.positions[fine[k]], atol=1e-9) and w.config == C719


def _with_sphere(outer_yaml_center, radius):
    src = bundled_case_path("tubular-outer")
    data = yaml.safe_load(src.read_text())
    data["environment"]["objects"].append({"type": "sphere", "name": "probe",
                                           "center": [float(x) for x in outer_yaml_center],
                                           "radius": radius})
    return parse_problem(data, base_dir=src.parent)


def test_obstacle_between_two_feasible_points_is_found_where_it_is(outer, full_path):
    """Two feasible points (70, 100); a 1 cm sphere on cable 2 at 60 % of the
    way: the path points stay feasible, the 10x check reports an environment collision at
    interval 0, fraction 0.6 only, and the 1x check (path points only) finds nothing."""
    two = sub(full_path, [70, 100])
    t = two.positions[0] + 0.6 * (two.positions[1] - two.positions[0])
    a = outer.configurations().exit_points(np.array([C719]))[0]
    b = t + two.rotations[0] @ outer.robot.anchors[2]
    prob = _with_sphere((a[2] + b) / 2, 0.01)
    ends = evaluate_poses(prob, [C719, C719], two.positions)
    assert ends.feasible.all()
    v = verify_between_points(prob, one_step(2, C719), two)
    env = [x for x in v.violations if x.constraint == "environment_collision"]
    assert len(env) == 1 and not v.ok
    x = env[0]
    assert (x.worst.interval, x.worst.fraction) == (0, pytest.approx(0.6))
    assert x.first == x.worst == x.last and x.n_samples == 1
    assert x.value < outer.robot.cable_diameter / 2
    np.testing.assert_allclose(x.worst.position, t, atol=1e-12)
    assert verify_between_points(prob, one_step(2, C719), two, refine=1).ok
    c = check_plan(prob, one_step(2, C719), two)
    d = json.loads(json.dumps(c.to_dict(), allow_nan=False))
    assert d["verification"]["violations"][0]["worst"]["fraction"] == pytest.approx(0.6)
    with pytest.raises(PlanViolationError, match="environment_collision") as e:
        c.raise_for_violations()
    assert isinstance(e.value, PlanningError)
    assert "interval 0 (P0->P1) at 0.60" in c.format()


def test_agrees_with_evaluate_pose_by_pose(outer, full_path):
    """Points 30..50 with C719 (infeasible at the start, a corner at 33): the worst margin and
    every violation run equal those of evaluate_poses called on each sample alone."""
    path = sub(full_path, np.arange(30, 51))
    plan = one_step(21, C719)
    v = verify_between_points(outer, plan, path, refine=5)
    s = sample_plan(outer, plan, path, 5)
    n = s["interval"].size
    assert n == v.n_samples == 20 * 6
    rows = [evaluate_poses(outer, s["config"][k:k + 1], s["positions"][k:k + 1],
                           s["rotations"][k:k + 1]) for k in range(n)]
    margin = np.array([r.capacity_margin[0] for r in rows])
    failed = np.array([r.failed[0] for r in rows])
    assert v.worst_margin == pytest.approx(margin.min(), rel=1e-12)
    assert v.worst_margin_at.interval == s["interval"][np.argmin(margin)]
    assert not v.ok
    for name, bit in CONSTRAINT_BITS.items():
        bad = (failed & bit) != 0
        starts = np.flatnonzero(np.diff(np.r_[0, bad.astype(int)]) == 1)
        got = [x for x in v.violations if x.constraint == name]
        assert len(got) == len(starts)
        for x, k in zip(got, starts):
            assert (x.first.interval, x.first.fraction) == (s["interval"][k], s["fraction"][k])
            assert x.n_samples == int(np.argmin(np.r_[bad[k:], False]))


def test_handover_interval_uses_both_configurations(outer, full_path):
    """Interval q - 1 is travelled with the old configuration up to and including P_q; the
    samples from P_q on use the new one."""
    path = sub(full_path, np.arange(200, 206))
    plan = {"steps": [{"first": 0, "last": 2, "config": C719},
                      {"first": 3, "last": 5, "config": 65}]}
    s = sample_plan(outer, plan, path, 4)
    iv, cf = s["interval"], s["config"]
    assert (cf[iv <= 2] == C719).all() and (cf[iv >= 3] == 65).all()
    at_q = np.flatnonzero(np.all(np.isclose(s["positions"], path.positions[3]), axis=1))
    assert sorted(cf[at_q].tolist()) == [65, C719]                # both sides of P_3
    c = check_plan(outer, plan, path, 4)
    assert c.handover_points == (3,) and len(c.sequences) == 1
    d = c.to_dict()
    json.dumps(d, allow_nan=False)                                # strict JSON (inf -> None)
    assert d["reconfigurations"][0]["step"] == 1 and d["reconfigurations"][0]["point"] == 3
    from rcdpr.planning import Plan, make_steps

    assignment = np.repeat([C719, 65], 3)
    p = Plan("exact", "mu1", assignment, make_steps(assignment, outer.configurations()), {}, 0.0)
    assert [x.cable for x in p.steps[1].changes] == sorted(c.sequences[0].order)
    c.annotate(p)
    d = p.to_dict()
    assert d["steps"][1]["sequence"]["order"] == list(c.sequences[0].order)
    assert [x.cable for x in p.steps[1].changes] == list(c.sequences[0].order)
    assert d["meta"]["verification"]["n_samples"] == c.verification.n_samples
    assert d["meta"]["verification"]["ok"] == c.ok


def test_one_point_path(outer, full_path):
    v = verify_between_points(outer, one_step(1, C719), sub(full_path, [100]))
    assert v.n_samples == 1 and v.ok


@pytest.mark.parametrize("refine", [0, -3, 1.5, True, "10"])
def test_bad_refine_names_the_field(outer, full_path, refine):
    with pytest.raises(ProblemError) as e:
        verify_between_points(outer, one_step(4, C719), sub(full_path, [160, 170, 180, 190]),
                              refine=refine)
    assert e.value.field == "refine"


def test_bad_plan_names_the_field(outer, full_path):
    path = sub(full_path, [160, 170, 180, 190])
    with pytest.raises(ProblemError) as e:
        verify_between_points(outer, one_step(3, C719), path)
    assert e.value.field.startswith("plan.steps")
    with pytest.raises(ProblemError) as e:
        verify_between_points(outer, one_step(4, -1), path)
    assert e.value.field.startswith("plan.steps")
    for bad, field in (({"steps": [{"first": 0, "config": C719}]}, "plan.steps[0]"),
                       ({"steps": []}, "plan.steps"), ({}, "plan.steps")):
        with pytest.raises(ProblemError) as e:
            check_plan(outer, bad, path)
        assert e.value.field == field


def test_orientation_is_interpolated_along_the_geodesic(outer, full_path):
    """Between two orientations 0.4 rad apart about one axis, sample f is rotated f * 0.4 rad
    from the first (scipy Rotation as the reference), and both ends are exact."""
    from scipy.spatial.transform import Rotation

    r0 = Rotation.from_euler("xyz", [0.1, -0.2, 0.3])
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    r1 = r0 * Rotation.from_rotvec(0.4 * axis)
    path = types.SimpleNamespace(positions=full_path.positions[[160, 170]],
                                 rotations=np.stack([r0.as_matrix(), r1.as_matrix()]))
    s = sample_plan(outer, one_step(2, C719), path, 8)
    for f, rot in zip(s["fraction"], s["rotations"]):
        ref = (r0 * Rotation.from_rotvec(f * 0.4 * axis)).as_matrix()
        np.testing.assert_allclose(rot, ref, atol=1e-12)
    np.testing.assert_allclose(s["rotations"][[0, -1]], path.rotations, atol=1e-12)
    assert verify_between_points(outer, one_step(2, C719), path, 8).n_samples == 9
