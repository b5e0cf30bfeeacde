"""rcdpr.execution.motion: limit-respecting, rest-to-rest time parameterization of a plan.

Independent checks: finite differences of densely sampled positions / lengths against the
reported velocities and accelerations; lengths against a per-cable numpy.linalg.norm loop; every
sample against the (unscaled) limits; the sampled positions against the path polyline; the run
durations against the closed-form bang-coast-bang time of a straight rest-to-rest motion (what
TOPP-RA must find when only the platform limits bind); drum angles against the motor's nominal
speed. Tolerances are stated where used.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rcdpr.errors import ProblemError
from rcdpr.execution import motion as M
from rcdpr.model import load_problem
from rcdpr.execution.trajectory import plan_trajectory

CASE = "tubular-outer"
#: Relative tolerance on the limits: samples may touch a limit up to float rounding.
LIMIT_RTOL = 1e-9


@pytest.fixture(scope="module")
def problem():
    return load_problem(CASE)


@pytest.fixture(scope="module")
def path(problem):
    return problem.discretized_path()


def _plan(n):
    # arbitrary valid configurations (motion does not need feasibility); a one-point step and a
    # one-point last step exercise the edge cases
    cuts = [0, 60, 150, 151, 300, n - 1, n]
    configs = [0, 1316, 56, 7316, 4431, 957]
    return {"steps": [{"first": a, "last": b - 1, "config": c}
                      for a, b, c in zip(cuts[:-1], cuts[1:], configs)]}


@pytest.fixture(scope="module")
def plan(path):
    return _plan(path.n_points)


@pytest.fixture(scope="module")
def motion(problem, path, plan):
    return M.plan_motion(problem, plan, path, hold_times=[0.0, 3.0, 2.0, 0.0, 4.0, 1.0])


@pytest.fixture(scope="module")
def tight(problem, path, plan):
    """Cable limits below the platform's, so they bind."""
    lim = M.MotionLimits.from_problem(problem, cable_speed=0.3, cable_accel=0.4)
    return M.plan_motion(problem, plan, path, lim)


DT = 1e-3


def _check_limits(samples, lim):
    for s in samples:
        assert np.linalg.norm(s.velocity, axis=1).max() <= lim.platform_speed * (1 + LIMIT_RTOL)
        assert (np.linalg.norm(s.acceleration, axis=1).max()
                <= lim.platform_accel * (1 + LIMIT_RTOL))
        assert np.abs(s.cable_velocity).max() <= lim.cable_speed * (1 + LIMIT_RTOL)
        assert np.abs(s.cable_acceleration).max() <= lim.cable_accel * (1 + LIMIT_RTOL)


# ------------------------------------------------------------------------------ limits
def test_limits_from_the_motor_data(problem):
    lim = M.MotionLimits.from_problem(problem)
    # 3000 rpm = 50 rev/s at the motor, 5 rev/s at the drum, pi * 0.15 m of cable per rev
    assert lim.cable_speed == pytest.approx(50 / 10 * math.pi * 0.15, rel=1e-12)
    assert lim.cable_speed == pytest.approx(2.356, abs=1e-3)
    assert (lim.platform_speed, lim.platform_accel, lim.cable_accel) == (0.5, 1.0, 2.0)
    assert (lim.drum_radius, lim.gearbox_ratio) == (0.075, 10.0)
    over = M.MotionLimits.from_problem(problem, platform_speed=0.2, cable_accel=0.7)
    assert (over.platform_speed, over.cable_accel, over.cable_speed) == (0.2, 0.7, lim.cable_speed)


def test_limits_need_the_motor_speed_or_an_explicit_limit(problem):
    robot = problem.robot.model_copy(update={"motor": None})
    bare = problem.model_copy(update={"robot": robot})
    with pytest.raises(ProblemError) as exc:
        M.MotionLimits.from_problem(bare)
    assert exc.value.field == "robot.motor.nominal_speed_rpm"
    lim = M.MotionLimits.from_problem(bare, cable_speed=1.0)
    assert lim.drum_radius is None
    s = M.sample_step(M.plan_motion(bare, _plan(450), None, lim), 0, 0.5)
    with pytest.raises(ProblemError, match="^joint_kind: drum_angle needs robot.motor"):
        s.joints("drum_angle")


@pytest.mark.parametrize("name", ["platform_speed", "platform_accel", "cable_speed",
                                  "cable_accel"])
@pytest.mark.parametrize("value", [0.0, -1.0, float("nan"), float("inf"), "fast"])
def test_bad_limits_name_the_field(problem, name, value):
    with pytest.raises(ProblemError) as exc:
        M.MotionLimits.from_problem(problem, **{name: value})
    assert exc.value.field == f"limits.{name}"


# ------------------------------------------------------------------------------ the plan
def _uniform_parts(samples):
    """(index arrays of) each step's samples on the uniform grid (drop the end sample)."""
    return [s for s in samples if len(s) > 4]


def _fd_check(x, v, a, dt, a_bound, smooth_tol):
    """Central differences of x (n, k) against v, and of v against a where a is smooth.

    Velocity: the error of a central difference is <= dt * |jump of a| / 4 <= dt * a_bound / 2
    where the acceleration steps (bang-bang switches) and O(dt^2) elsewhere. Acceleration: only
    where a changes by less than ``smooth_tol`` over the two intervals (not across a switch);
    there the error is O(dt * jerk) <= smooth_tol. Returns the fraction of samples checked.
    """
    vfd = (x[2:] - x[:-2]) / (2 * dt)
    np.testing.assert_allclose(vfd, v[1:-1], rtol=0, atol=dt * a_bound / 2 + 1e-9)
    afd = (v[2:] - v[:-2]) / (2 * dt)
    smooth = np.all(np.abs(a[2:] - a[:-2]) < smooth_tol, axis=1)
    np.testing.assert_allclose(afd[smooth], a[1:-1][smooth], rtol=0, atol=smooth_tol + 1e-6)
    return smooth.mean()


@pytest.mark.parametrize("which", ["motion", "tight"])
def test_finite_differences_match_the_reported_derivatives(request, which):
    mo = request.getfixturevalue(which)
    lim = mo.limits
    checked = []
    for s in M.sample_plan(mo, DT):
        n = len(s) - 1                         # the last sample is at T, off the dt grid
        if n < 3:
            continue
        sl = slice(0, n)
        checked.append(_fd_check(s.position[sl], s.velocity[sl], s.acceleration[sl], DT,
                                 2 * lim.platform_accel, 0.01))
        checked.append(_fd_check(s.length[sl], s.cable_velocity[sl], s.cable_acceleration[sl],
                                 DT, 2 * lim.cable_accel + 2 * lim.platform_accel, 0.01))
    # the acceleration check is not vacuous: most samples are away from a switch
    assert min(checked) > 0.9, checked


def test_lengths_are_the_inverse_kinematics_of_the_sampled_pose(problem, motion):
    s = M.sample_step(motion, 1, 0.05)
    b = problem.robot.anchors
    ref = np.array([[np.linalg.norm(s.exit_points[i, c] - (s.position[i] + s.rotation[i] @ b[c]))
                     for c in range(b.shape[0])] for i in range(len(s))])
    np.testing.assert_allclose(s.length, ref, rtol=0, atol=1e-12)


@pytest.mark.parametrize("which, rate", [("motion", 1000.0), ("motion", 137.0),
                                         ("tight", 1000.0)])
def test_no_sample_exceeds_a_limit(request, which, rate):
    mo = request.getfixturevalue(which)
    _check_limits(M.sample_plan(mo, 1.0 / rate), mo.limits)


def test_tight_cable_limits_bind(tight, motion):
    # the cable limits are reached (within the TOPP-RA margin), so the previous test is not
    # vacuous, and they slow the plan down
    s = M.sample_plan(tight, DT)
    vmax = max(np.abs(x.cable_velocity).max() for x in s)
    amax = max(np.abs(x.cable_acceleration).max() for x in s)
    assert vmax > 0.97 * tight.limits.cable_speed and amax > 0.97 * tight.limits.cable_accel
    assert tight.motion_time > 1.2 * motion.motion_time


def test_durations_are_the_bang_coast_bang_time(motion, problem, path, plan):
    # with only the platform limits binding, a time-optimal rest-to-rest straight motion of
    # length L takes 2 sqrt(L / a) (L < v^2 / a) or L / v + v / a; TOPP-RA's grid costs < 1 %
    loose = M.MotionLimits.from_problem(problem, cable_speed=100.0, cable_accel=100.0)
    mo = M.plan_motion(problem, plan, path, loose)
    v, a = loose.platform_speed, loose.platform_accel
    for run in mo.runs:
        L = run.length
        ref = 2 * math.sqrt(L / a) if L < v * v / a else L / v + v / a
        assert ref <= run.duration <= ref * 1.01 + 1e-9, (L, run.duration, ref)


def test_rest_at_every_reconfiguration_and_corner(motion, path, plan):
    samples = M.sample_plan(motion, 0.01)
    steps = plan["steps"]
    for k, s in enumerate(samples):
        for j in (0, -1):                                    # rest at both ends of a step
            assert np.all(s.velocity[j] == 0) and np.all(s.cable_velocity[j] == 0)
            assert np.all(s.acceleration[j] == 0) or j == 0
        np.testing.assert_allclose(s.position[0], path.positions[steps[k]["first"]], atol=1e-12)
        if k > 0:
            prev = samples[k - 1]
            # the platform stops at the hand-over pose, which is step k's first point
            np.testing.assert_allclose(prev.position[-1], s.position[0], atol=1e-12)
            assert M.handover_index(np.repeat(np.arange(len(steps)), [
                st_["last"] - st_["first"] + 1 for st_ in steps]), k) == steps[k]["first"]
            # the hold (the pulley moves) lies between the end of k-1 and the start of k
            assert s.time[0] - prev.time[-1] == pytest.approx(motion.hold_times[k], abs=1e-9)
    # every run starts and ends at rest (corners included), at path points
    for run in motion.runs:
        assert run.sd[0] == 0 and run.sd[-1] == 0 and np.all(run.sd >= 0)
        np.testing.assert_allclose(run.start + run.length * run.direction,
                                   path.positions[run.last], atol=1e-9)
    # the runs cover the path without gaps, and the via points (corners) are run ends
    ends = [(r.first, r.last) for r in motion.runs]
    assert ends[0][0] == 0 and ends[-1][1] == path.n_points - 1
    assert all(a[1] == b[0] for a, b in zip(ends[:-1], ends[1:]))
    corners = set(np.flatnonzero(path.is_via)) - {0, path.n_points - 1}
    assert corners <= {r.last for r in motion.runs}
    assert motion.duration == pytest.approx(motion.hold_times.sum() + motion.motion_time)


def _distance_to_polyline(p, pts):
    a, b = pts[:-1], pts[1:]
    ab = b - a
    t = np.clip(np.einsum("nij,ij->ni", p[:, None] - a, ab) / np.einsum("ij,ij->i", ab, ab),
                0, 1)
    return np.linalg.norm(p[:, None] - (a + t[..., None] * ab), axis=2).min(axis=1)


def test_the_path_is_followed(problem, motion, path, plan):
    tr = plan_trajectory(problem, plan, path)
    for k, s in enumerate(M.sample_plan(motion, 0.01)):
        first = plan["steps"][k]["first"]
        end = plan["steps"][k + 1]["first"] if k + 1 < len(plan["steps"]) else path.n_points - 1
        pts = path.positions[first:end + 1]
        if len(pts) > 1:
            assert _distance_to_polyline(s.position, pts).max() < 1e-9
        # the exit points are the step's configuration
        np.testing.assert_array_equal(s.exit_points[0], tr.exit_points[first])


def test_path_index_is_the_last_point_passed(motion, path, plan):
    for k, s in enumerate(M.sample_plan(motion, 0.01)):
        idx = s.path_index
        assert idx[0] == plan["steps"][k]["first"] and np.all(np.diff(idx) >= 0)
        end = plan["steps"][k + 1]["first"] if k + 1 < len(plan["steps"]) else path.n_points - 1
        assert idx[-1] == end
        # the sample lies between point idx and idx + 1 (on the segment, not past idx + 1)
        nxt = np.minimum(idx + 1, path.n_points - 1)
        seg = path.positions[nxt] - path.positions[idx]
        frac = np.einsum("ij,ij->i", s.position - path.positions[idx], seg) / np.maximum(
            np.einsum("ij,ij->i", seg, seg), 1e-300)
        assert np.all((frac >= -1e-9) & (frac <= 1 + 1e-9))


def test_drum_angles_from_drum_radius_and_gearbox(motion):
    s = M.sample_step(motion, 2, 0.01)
    th, w, al = s.joints("drum_angle")
    np.testing.assert_allclose(th, s.length * 10 / 0.075)
    # at the cable speed limit the motor turns at its nominal 3000 rpm
    assert motion.limits.cable_speed * 10 / 0.075 == pytest.approx(3000 * 2 * math.pi / 60)
    np.testing.assert_allclose(w, s.cable_velocity * 10 / 0.075)
    np.testing.assert_allclose(al, s.cable_acceleration * 10 / 0.075)
    assert s.joints("length")[0] is s.length
    with pytest.raises(ProblemError, match="^joint_kind"):
        s.joints("motor")


# ------------------------------------------------------------------------------ properties
@st.composite
def small_cases(draw):
    n = draw(st.integers(2, 6))
    pts = [np.array([0.0, 0.0, 1.5])]
    for _ in range(n - 1):
        step = np.array([draw(st.floats(-0.8, 0.8)) for _ in range(3)])
        if np.linalg.norm(step) < 0.05:
            step = np.array([0.1, 0.0, 0.0])
        pts.append(np.clip(pts[-1] + step, [-1.5, -2.5, 0.5], [1.5, 2.5, 3.0]))
    n_steps = draw(st.integers(1, n))
    cuts = sorted(draw(st.sets(st.integers(1, n - 1), min_size=n_steps - 1,
                               max_size=n_steps - 1))) if n_steps > 1 else []
    limits = dict(platform_speed=draw(st.floats(0.05, 2.0)),
                  platform_accel=draw(st.floats(0.05, 5.0)),
                  cable_speed=draw(st.floats(0.05, 3.0)),
                  cable_accel=draw(st.floats(0.05, 5.0)))
    return np.array(pts), cuts, limits


@settings(max_examples=40)
@given(small_cases())
def test_random_paths_and_limits(problem, case):
    pts, cuts, lim_kw = case
    n = len(pts)
    step = np.zeros(n, dtype=np.intp)
    for c in cuts:
        step[c:] += 1
    cs = problem.configurations()
    ep = cs.exit_points([0, 1316, 7316, 4431, 56, 957])[step % 6]
    lim = M.MotionLimits.from_problem(problem, **lim_kw)
    rot = np.broadcast_to(np.eye(3), (n, 3, 3))
    mo = M.parameterize(problem.robot.anchors, pts, rot, step, ep, lim)
    samples = M.sample_plan(mo, 0.005)
    _check_limits(samples, lim)
    for k, s in enumerate(samples):
        first = int(np.flatnonzero(step == k)[0])
        end = int(np.flatnonzero(step == k + 1)[0]) if k + 1 <= step.max() else n - 1
        seg = pts[first:end + 1]
        if len(seg) > 1 and np.ptp(seg, axis=0).max() > 0:
            assert _distance_to_polyline(s.position, seg).max() < 1e-9
        np.testing.assert_allclose(s.position[-1], pts[end], atol=1e-9)
        assert np.all(s.velocity[[0, -1]] == 0) and np.all(s.cable_velocity[[0, -1]] == 0)


# ------------------------------------------------------------------------------ bad input
def _arrays(problem, n=5):
    pos = np.column_stack([np.linspace(0, 1, n), np.zeros(n), np.full(n, 1.5)])
    ep = np.repeat(problem.configurations().exit_points([0]), n, axis=0)
    return dict(anchors=problem.robot.anchors, positions=pos,
                rotations=np.broadcast_to(np.eye(3), (n, 3, 3)),
                step=np.zeros(n, dtype=np.intp), exit_points=ep,
                limits=M.MotionLimits.from_problem(problem))


@pytest.mark.parametrize("change, field", [
    (lambda a: a["positions"].__setitem__((2, 1), np.nan), "positions"),
    (lambda a: a.update(positions=np.zeros((5, 2))), "positions"),
    (lambda a: a.update(positions=np.zeros((0, 3)), rotations=np.zeros((0, 3, 3)),
                        exit_points=np.zeros((0, 8, 3)), step=np.zeros(0, dtype=int)),
     "positions"),
    (lambda a: a.update(exit_points=np.full((5, 8, 3), np.inf)), "exit_points"),
    (lambda a: a.update(exit_points=np.zeros((5, 7, 3))), "exit_points"),
    (lambda a: a.update(rotations=np.zeros((4, 3, 3))), "rotations"),
    (lambda a: a.update(step=np.array([0, 1, 0, 1, 1])), "step"),
    (lambda a: a.update(step=np.array([0, 0, 2, 2, 2])), "step"),
    (lambda a: a.update(step=np.zeros(5)), "step"),
    (lambda a: a.update(hold_times=[-1.0]), "hold_times"),
    (lambda a: a.update(hold_times=[float("nan")]), "hold_times"),
    (lambda a: a.update(limits={"platform_speed": 1}), "limits"),
    (lambda a: a.update(grid_step=0.0), "grid_step"),
    (lambda a: a.update(corner_angle=float("nan")), "corner_angle"),
])
def test_bad_input_names_the_field(problem, change, field):
    args = _arrays(problem)
    change(args)
    with pytest.raises(ProblemError) as exc:
        M.parameterize(**args)
    assert exc.value.field == field


def test_orientation_change_without_a_stop_is_refused(problem):
    args = _arrays(problem)
    rot = np.array(args["rotations"])
    rot[3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    args["rotations"] = rot
    with pytest.raises(ProblemError, match="^rotations: the orientation changes between points"):
        M.parameterize(**args)


def test_sample_step_bad_arguments(motion):
    with pytest.raises(ProblemError, match="^dt"):
        M.sample_step(motion, 0, 0.0)
    with pytest.raises(ProblemError, match="^k: step 9 out of range"):
        M.sample_step(motion, 9, 0.01)
