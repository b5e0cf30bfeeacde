"""The motion model of a pulley move (rcdpr.execution.pulley_move): winch ramps within the
limits, the time-optimal duration (against TOPP-RA on the same one-coordinate path), the
lengths of every phase, continuity of the set-points of a whole reconfiguration.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from rcdpr.constraints.statics import cable_geometry
from rcdpr.errors import ProblemError
from rcdpr.execution.motion import MotionLimits
from rcdpr.execution.pulley_move import (DEFAULT_PAYOUT_SLACK, WinchRamp, move_setpoints,
                                         plan_moves, sample_ramp)
from rcdpr.model import load_problem

LIM = MotionLimits(platform_speed=0.5, platform_accel=1.0, cable_speed=2.356, cable_accel=2.0)


class _Line:
    """``q(s) = [s]`` on ``[0, d]``: a single coordinate for TOPP-RA."""

    def __init__(self, d):
        self.d = d

    def __call__(self, ss, order=0):
        ss = np.atleast_1d(np.asarray(ss, dtype=float))
        col = ss if order == 0 else (np.ones_like(ss) if order == 1 else np.zeros_like(ss))
        return col[:, None]

    dof = 1

    @property
    def path_interval(self):
        return np.array([0.0, self.d])


def toppra_duration(d, v, a):
    import toppra.algorithm as algo
    import toppra.constraint as con

    grid = np.linspace(0.0, d, 401)
    inst = algo.TOPPRA([con.JointVelocityConstraint(np.array([[-v, v]])),
                        con.JointAccelerationConstraint(
                            np.array([[-a, a]]),
                            discretization_scheme=con.DiscretizationType.Interpolation)],
                       _Line(d), gridpoints=grid, solver_wrapper="seidel")
    sd = np.maximum(inst.compute_parameterization(0.0, 0.0)[1], 0.0)
    return float(np.sum(2.0 * np.diff(grid) / (sd[1:] + sd[:-1])))


@pytest.mark.parametrize("d", [0.05, 1.25, 4.0])          # triangle, trapezoids
def test_ramp_duration_is_toppras_time_optimum(d):
    r = WinchRamp(1.0, 1.0 + d, LIM.cable_speed, LIM.cable_accel)
    assert r.duration == pytest.approx(toppra_duration(d, LIM.cable_speed, LIM.cable_accel),
                                       rel=5e-3)


@settings(max_examples=60, deadline=None)
@given(start=st.floats(0.5, 8.0), delta=st.floats(-5.0, 5.0), v=st.floats(0.05, 3.0),
       a=st.floats(0.1, 5.0))
def test_ramp_dense_samples_within_limits_rest_to_rest(start, delta, v, a):
    r = WinchRamp(start, start + delta, v, a)
    tau = np.linspace(0.0, r.duration, 2001)
    length, vel, acc = r.at(tau)
    assert length[0] == pytest.approx(start) and length[-1] == pytest.approx(start + delta)
    assert vel[0] == 0.0 and vel[-1] == pytest.approx(0.0, abs=1e-12)
    assert np.abs(vel).max() <= v * (1 + 1e-9) and np.abs(acc).max() <= a * (1 + 1e-9)
    # monotone, and the velocity is the derivative of the length (finite differences)
    assert np.all(np.diff(length) * np.sign(delta or 1.0) >= -1e-12)
    if r.duration > 0:
        fd = np.gradient(length, tau)
        assert np.abs(fd - vel)[5:-5].max() <= 2 * a * (tau[1] - tau[0]) + 1e-9
    # a sampled stream never steps more than v dt
    t, l, _, _ = sample_ramp(r, 0.01)
    assert np.abs(np.diff(l)).max(initial=0.0) <= v * 0.01 * (1 + 1e-9)
    assert t[-1] == pytest.approx(r.duration) and l[-1] == pytest.approx(start + delta)


@pytest.fixture(scope="module")
def outer():
    return load_problem("tubular-outer")


def _reconfiguration(problem):
    cs = problem.configurations()
    ep = np.asarray(cs.exit_points(np.array([0, cs.n_configs - 1])), float)
    pose = np.array([3.5, 2.25, 1.5])
    moving = np.flatnonzero(np.abs(ep[1] - ep[0]).max(axis=1) > 1e-9)
    return pose, ep[0], ep[1], moving


def test_moves_pay_out_beyond_both_taut_lengths_and_end_taut(outer):
    pose, old, new, moving = _reconfiguration(outer)
    assert moving.size >= 2
    rot = np.eye(3)
    moves = plan_moves(outer.robot.anchors, pose, rot, old, new, moving, LIM, step=3,
                       pulley_speed=0.25)
    g = cable_geometry(np.stack([old, new]), pose, rot, outer.robot.anchors)
    for i, (mv, c) in enumerate(zip(moves, moving)):
        assert (mv.step, mv.position, mv.cable) == (3, i, c)
        assert mv.length_before == pytest.approx(g.length[0, c])
        assert mv.length_after == pytest.approx(g.length[1, c])
        assert mv.length_payout == pytest.approx(max(g.length[:, c]) + DEFAULT_PAYOUT_SLACK)
        # along the straight pulley travel the taut length stays below the paid-out one
        s = np.linspace(0, 1, 101)[:, None]
        path = old[c] + s * (new[c] - old[c])
        d = np.linalg.norm(path - (pose + outer.robot.anchors[c]), axis=1)
        assert d.max() < mv.length_payout
        assert mv.travel_time == pytest.approx(np.linalg.norm(new[c] - old[c]) / 0.25)
        assert mv.duration == pytest.approx(mv.payout.duration + mv.travel_time
                                            + mv.takeup.duration)
        # the ramps run at CABLE_MARGIN of the limits, like the path motion
        assert mv.payout.speed == pytest.approx(0.99 * LIM.cable_speed)
        assert mv.payout.accel == pytest.approx(0.99 * LIM.cable_accel)


def test_reconfiguration_set_points_are_continuous_and_hold_the_other_cables(outer):
    pose, old, new, moving = _reconfiguration(outer)
    rot = np.eye(3)
    moves = plan_moves(outer.robot.anchors, pose, rot, old, new, moving, LIM)
    g = cable_geometry(np.stack([old, new]), pose, rot, outer.robot.anchors)
    held = g.length[0].copy()
    stream = [held.copy()]
    dt = 0.01
    for mv in moves:
        for phase in ("payout", "takeup"):
            _, L, V, _ = move_setpoints(mv, held, phase, dt)
            others = np.r_[0:mv.cable, mv.cable + 1:L.shape[1]]
            assert np.array_equal(L[:, others], np.tile(held[others], (len(L), 1)))
            assert np.all(V[:, others] == 0)
            stream.extend(L)
            held = L[-1].copy()
    stream = np.array(stream)
    assert np.allclose(stream[-1], g.length[1])               # taut at the new exit points
    assert np.abs(np.diff(stream, axis=0)).max() <= LIM.cable_speed * dt * (1 + 1e-9)


def test_bad_arguments_name_the_field(outer):
    pose, old, new, moving = _reconfiguration(outer)
    b = outer.robot.anchors
    for kw, field in (({"pulley_speed": 0.0}, "pulley_speed"),
                      ({"payout_slack": -1.0}, "payout_slack")):
        with pytest.raises(ProblemError, match=field):
            plan_moves(b, pose, np.eye(3), old, new, moving, LIM, **kw)
    with pytest.raises(ProblemError, match="order"):
        plan_moves(b, pose, np.eye(3), old, new, [0, 0], LIM)
    with pytest.raises(ProblemError, match="exit_new"):
        plan_moves(b, pose, np.eye(3), old, new[:3], moving, LIM)
    assert math.isfinite(WinchRamp(1.0, 1.0, 1.0, 1.0).duration)
