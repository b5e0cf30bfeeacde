"""rcdpr.execution.setpoint_check: the winch driver's per-tick limit check.

Checked against closed-form profiles (bang-coast-bang at exactly the limits, scaled above
them), a vectorized re-implementation over random streams (hypothesis), and the old executor's
point-per-tick stream the issue measured (speed = spacing x rate).
"""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rcdpr.execution.setpoint_check import SetpointChecker

V, A = 2.36, 2.0


def bang_coast_bang(distance, v, a, dt, m=3):
    """Rest-to-rest profile at exactly (v, a): t (n,), L (n, m), l' (n, m)."""
    t_a = v / a
    d_a = 0.5 * a * t_a ** 2
    t_c = (distance - 2 * d_a) / v
    T = 2 * t_a + t_c
    t = np.arange(0.0, T + dt / 2, dt)
    s = np.where(t < t_a, 0.5 * a * t ** 2,
                 np.where(t < t_a + t_c, d_a + v * (t - t_a),
                          distance - 0.5 * a * np.clip(T - t, 0, None) ** 2))
    sd = np.where(t < t_a, a * t, np.where(t < t_a + t_c, v, a * np.clip(T - t, 0, None)))
    signs = np.array([1.0, -1.0, 0.5])[:m]
    return t, 5.0 + s[:, None] * signs, sd[:, None] * signs


def run(chk, t, L, v=None, seg=None):
    for k in range(len(t)):
        chk.tick(t[k], L[k], None if v is None else v[k],
                 segment=None if seg is None else seg[k])
    return chk.stats


@pytest.mark.parametrize("dt", [0.01, 0.002])
def test_profile_at_the_limits_passes_and_reaches_them(dt):
    t, L, v = bang_coast_bang(3.0, V, A, dt)
    s = run(SetpointChecker(V, A), t, L, v)
    assert s.ticks == len(t) and s.speed_violations == s.accel_violations == s.nonfinite == 0
    assert s.max_speed == pytest.approx(V, rel=1e-9)
    assert A * 0.95 < s.max_accel <= A * (1 + 1e-9)
    # without velocities: lengths only (second differences)
    s = run(SetpointChecker(V, A), t, L)
    assert s.speed_violations == s.accel_violations == 0 and s.max_speed <= V * (1 + 1e-9)


def test_profiles_above_the_limits_are_flagged():
    t, L, v = bang_coast_bang(3.0, 1.02 * V, A, 0.01)
    s = run(SetpointChecker(V, A), t, L, v)
    assert s.speed_violations > 0 and s.accel_violations == 0
    assert "cable speed" in s.first_violation
    t, L, v = bang_coast_bang(3.0, V, 1.05 * A, 0.01)
    s = run(SetpointChecker(V, A), t, L, v)
    assert s.accel_violations > 0 and s.speed_violations == 0
    s = run(SetpointChecker(V, A), t, L)                     # lengths only
    assert s.accel_violations > 0 and s.speed_violations == 0


def test_the_old_point_per_tick_stream_is_flagged():
    # one path point (0.11 m apart) per tick at 100 Hz, velocity empty -> 11 m/s
    t = np.arange(50) * 0.01
    L = 5.0 + 0.11 * np.arange(50)[:, None] * np.ones((1, 8))
    s = run(SetpointChecker(V, A), t, L)
    assert s.speed_violations == 49 and s.max_speed == pytest.approx(11.0)


def test_nonfinite_and_reconfiguration_jumps():
    chk = SetpointChecker(V, A, tick=0.01)
    assert chk.tick(0.0, [1.0, 2.0], [0.0, 0.0], segment=0)
    assert not chk.tick(0.01, [1.0, np.nan], [0.0, 0.0], segment=0)
    assert not chk.tick(0.02, [1.0, 2.0], [0.0, 0.0], efforts=[1.0, np.inf], segment=0)
    assert chk.stats.nonfinite == 2 and chk.stats.speed_violations == 0
    # a 0.95 m jump across a reconfiguration (platform at rest, pulley moved) restarts the
    # speed differences but is a jump: a winch cannot follow it
    assert chk.tick(0.03, [1.0, 2.0], [0.0, 0.0], segment=0)
    assert not chk.tick(0.04, [1.95, 2.0], [0.0, 0.0], segment=1)
    assert chk.stats.speed_violations == 0 and chk.stats.jumps == 1
    # ... and inside a configuration it is both
    assert not chk.tick(0.05, [2.9, 2.0], [0.0, 0.0], segment=1)
    assert chk.stats.speed_violations == 1 and chk.stats.jumps == 2
    assert "stepped 0.95 m" in chk.stats.events[0] and "average" in chk.stats.events[-1]


@given(st.lists(st.tuples(st.floats(0.001, 0.05), st.floats(-0.05, 0.05),
                          st.floats(-3.0, 3.0)), min_size=2, max_size=40))
def test_counts_match_a_vectorized_reference(steps):
    dt = np.array([s[0] for s in steps])
    t = np.cumsum(dt)
    L = 3.0 + np.cumsum([s[1] for s in steps])[:, None]
    v = np.array([s[2] for s in steps])[:, None]
    s = run(SetpointChecker(V, A, rel_tol=0.0), t, L, v)
    # reference: per tick, reported speed, mean speed since the previous tick, mean accel
    over_v = np.abs(v[:, 0]) > V
    mean_v = np.r_[False, np.abs(np.diff(L[:, 0])) / np.diff(t) > V]
    mean_a = np.r_[False, np.abs(np.diff(v[:, 0])) / np.diff(t) > A]
    assert s.speed_violations == int(over_v.sum() + mean_v.sum())
    assert s.accel_violations == int(mean_a.sum())


def test_trajectory_points():
    chk = SetpointChecker(V, A)
    t = np.array([0.0, 0.5, 1.0, 1.5])
    p = np.array([[0.0], [0.5], [1.0], [3.0]])                      # last: 4 m/s on average
    vel = np.array([[0.0], [1.0], [2.5], [0.0]])                    # 2.5 > 2.36
    acc = np.array([[np.nan], [2.0], [1.0], [np.inf]])              # first: left empty
    assert chk.trajectory(t, p, vel, acc) == 2
    s = chk.stats
    assert s.trajectory_points == 4 and s.trajectory_violations == 2 and s.nonfinite == 1
    assert "velocity 2.5" in s.events[0] and "non-finite" in s.events[1]
    assert "mean speed 4" in s.events[1]
    assert chk.trajectory(t[:3], p[:3], vel[:3] * 0.5, np.full((3, 1), 1.0)) == 0
    line = s.line()
    assert "trajectory_points=7" in line and "trajectory_violations=2" in line


@pytest.mark.parametrize("tick", [None, 0.01])
def test_a_jump_across_a_pause_is_flagged_whatever_the_pause(tick):
    """The demo's old stream: at rest, 1.6 s without set-points (a pulley move), then 1.25 m
    further. Its mean speed (0.78 m/s) is within the limit; its step is not within v_max x tick."""
    t, L, v = bang_coast_bang(3.0, V, A, 0.01)
    t2 = t[-1] + 1.6 + t
    L2 = L[-1] + 1.25 + (L - L[0])
    chk = SetpointChecker(V, A, tick=tick)
    s = run(chk, np.r_[t, t2], np.r_[L, L2], np.r_[v, v], seg=[0] * len(t) + [1] * len(t))
    assert s.speed_violations == 0                        # what the mean-speed test sees
    assert s.jumps == 1 and "stepped 1.25 m" in s.first_violation
    assert s.max_step == pytest.approx(1.25)
    # the same stream with the 1.25 m paid out as a ramp within the limits: no jump
    from rcdpr.execution.pulley_move import WinchRamp, sample_ramp

    _, ramp, rv, _ = sample_ramp(WinchRamp(L[-1, 0], L[-1, 0] + 1.25, V, A), 0.01)
    tr = t[-1] + 0.01 + 0.01 * np.arange(len(ramp))
    Lr = np.tile(L[-1], (len(ramp), 1))
    Lr[:, 0] = ramp
    Vr = np.zeros_like(Lr)
    Vr[:, 0] = rv
    chk = SetpointChecker(V, A, tick=tick)
    s = run(chk, np.r_[t, tr], np.r_[L, Lr], np.r_[v, Vr])
    assert s.jumps == s.speed_violations == s.accel_violations == 0
    assert s.max_step <= V * 0.01 + 1e-12


def test_jump_tolerance_is_the_stated_one():
    chk = SetpointChecker(V, A, tick=0.01, jump_tolerance=1e-3)
    for k, x in enumerate([0.0, 0.0, V * 0.01 + 0.9e-3, V * 0.02 + 0.9e-3 + 1.2e-3]):
        chk.tick(0.01 * k, np.array([x]), None)
    assert chk.stats.jumps == 1


def test_a_ramp_at_its_acceleration_limit_passes_on_epoch_stamps_from_a_near_origin():
    """A winch ramp at a = 1.98 m/s^2 sampled every 10 ms ends with a sliver interval (~12 us
    here). Stamped in integer ns at an epoch of ~1.8e9 s, it passes the 2 m/s^2 check with
    times taken from a near origin, as the winch driver takes them; epoch seconds as floats
    resolve ~0.24 us and turn the sliver into a false acceleration violation."""
    from rcdpr.execution.pulley_move import WinchRamp, sample_ramp

    T = 0.2 + 12e-6                                 # a triangle ramp of 20 ticks and 12 us
    ramp = WinchRamp(start=4.0, end=4.0 + 1.98 * (T / 2) ** 2, speed=0.5, accel=1.98)
    tau, l, v, _ = sample_ramp(ramp, 0.01)
    sliver = np.diff(tau)[-1]
    assert 1e-6 < sliver < 1e-3                     # the case this test is about
    def run(times):
        chk = SetpointChecker(2.36, 2.0)
        for t, li, vi in zip(times, l, v):
            chk.tick(t, [li], [vi])
        return chk.stats

    flagged_on_floats = 0
    for offset in range(0, 2000, 37):               # where the stamps fall on the float grid
        stamps = 1_797_946_378_000_000_000 + offset + np.round(tau * 1e9).astype(np.int64)
        near = run((stamps - stamps[0]) * 1e-9)
        assert near.accel_violations == 0 and near.max_accel <= 1.98 * (1 + 1e-4), near
        flagged_on_floats += run(stamps * 1e-9).accel_violations
    assert flagged_on_floats > 0                    # the float epoch's rounding, for contrast
