"""rcdpr.app.execution: the executor's step loop without ROS, through a port that records.

The port below keeps a simulated clock (``sleep`` and waiting for an ack advance it), so the
times and stamps are exact. Checked: a whole task (the plan first, then per step its changes
one cable at a time in the sequence's order, each acknowledged before the next, the
trajectory, every set-point of :func:`rcdpr.execution.plan_layout.task_setpoints` with the
stamp it is due at); a failing pulley and a missing acknowledgement (the task stops before the
step moves); pause and resume at a stop (a stop trajectory, then the rest, every later stamp
shifted by the time held); cancel at a stop and while waiting for an acknowledgement.
"""

from __future__ import annotations

import numpy as np
import pytest

from rcdpr.app import execution as X
from rcdpr.execution import motion as M
from rcdpr.execution import plan_layout as PL
from rcdpr.model import load_problem

CASE = "tubular-inner"
CONFIGS = (380, 381, 390)          # min-norm tensions exist on the first 60 points of the path
N_EACH = 5
T0 = 1_000.0                       # port clock at the start [s]


@pytest.fixture(scope="module")
def problem():
    return load_problem(CASE)


@pytest.fixture(scope="module")
def task(problem):
    path = problem.discretized_path()
    n = N_EACH * len(CONFIGS)
    ep = problem.configurations().exit_points(list(CONFIGS))
    steps = [(k * N_EACH, (k + 1) * N_EACH - 1, list(range(8)), ep[k])
             for k in range(len(CONFIGS))]
    lay = PL.layout_plan(path.positions[:n], np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)), steps, n, 8)
    limits = M.MotionLimits.from_problem(problem)
    return X.prepare_task(problem, PL.robot_id(problem), lay, CONFIGS, limits, 0.01)


class Port:
    """An ExecutionPort that records every call, with a simulated clock."""

    ack_topic = "test/acks"

    def __init__(self, ack=lambda step, cable: X.Ack(True), pause=None, cancel_at=None):
        self.t = T0
        self.ack, self.pause, self.cancel_at = ack, pause, cancel_at
        self.events, self.cancel, self.pause_end = [], False, -1.0
        self.setpoint_steps = set()

    def now_ns(self):
        return int(round(self.t * 1e9))

    def monotonic(self):
        return self.t

    def sleep(self, seconds):
        self.t += seconds

    def cancel_requested(self):
        return self.cancel

    def paused(self):
        return self.t < self.pause_end

    def publish_plan(self, stamp_ns):
        self.events.append(("plan", stamp_ns))

    def request_change(self, step, change, stamp_ns):
        self.events.append(("request", step, None if change is None else change.cable))

    def wait_ack(self, step, cable, timeout):
        ack = self.ack(step, cable)
        if ack is None:
            self.t += timeout
        return ack

    def publish_trajectory(self, stamp_ns, start_ns, times, q, v, a):
        self.events.append(("trajectory", stamp_ns, start_ns, len(times)))

    def publish_setpoint(self, stamp_ns, position, quaternion, q, v, tension):
        step = self.current_step()
        if step not in self.setpoint_steps:
            self.setpoint_steps.add(step)
            if self.pause is not None and self.pause[0] == step:
                self.pause_end = self.t + self.pause[1]
            if self.cancel_at == step:
                self.cancel = True
        self.events.append(("setpoint", stamp_ns, np.array(position), np.array(q),
                            np.array(tension)))

    def publish_markers(self, step, path, exit_points, position, rotation, configuration):
        self.events.append(("markers", step, configuration))

    def feedback(self, step, path_index, state):
        self.events.append(("feedback", step, path_index, state))

    def flush(self):
        self.events.append(("flush",))

    def log(self, level, text):
        self.events.append(("log", level, text))

    def current_step(self):
        return max([e[1] for e in self.events if e[0] == "feedback"], default=0)

    def of(self, kind):
        return [e for e in self.events if e[0] == kind]


def _run(task, port, **settings):
    session = X.ExecutionSession(task, port, X.ExecutionSettings(**settings))
    return session, session.run


def test_a_whole_task_publishes_every_setpoint_at_its_due_time(task):
    port = Port()
    session, run = _run(task, port)
    run()
    assert session.steps_done == 3 and session.last_point == 3 * N_EACH - 1
    assert port.events[0] == ("plan", int(T0 * 1e9))
    # the changes: one request per moved cable, in the sequence's order; step 0 whole
    requests = [(e[1], e[2]) for e in port.of("request")]
    expected = [(0, None)] + [(k, c) for k in (1, 2) for c, *_ in task.changes[k][1]]
    assert requests == expected and len(requests) > 3
    for k in (1, 2):
        assert [c for c, *_ in task.changes[k][1]] == list(task.changes[k][0].order)
    # the set-points: exactly task_setpoints', stamped when due
    sps = port.of("setpoint")
    assert len(sps) == sum(len(sp.samples) for sp in task.setpoints)
    i = 0
    for k, sp in enumerate(task.setpoints):
        s = sp.samples
        traj = [e for e in port.of("trajectory")][k]
        assert traj[3] == len(s) and traj[2] - traj[1] == int(X.LEAD * 1e9)
        for j in range(len(s)):
            _, stamp, pos, q, tension = sps[i + j]
            np.testing.assert_array_equal(pos, s.position[j])
            np.testing.assert_array_equal(q, s.joints(task.joint_kind)[0][j])
            np.testing.assert_array_equal(tension, sp.tensions[j])
            due = traj[1] * 1e-9 + X.LEAD + s.time[j] - s.time[0]
            assert abs(stamp * 1e-9 - due) < 2e-9
        i += len(s)
    states = [e[3] for e in port.of("feedback")]
    assert X.PAUSED not in states and states.count(X.RECONFIGURING) == 3


def test_a_step_is_requested_only_after_the_previous_change_is_acknowledged(task):
    order = []

    def ack(step, cable):
        order.append((step, cable))
        return X.Ack(True)

    port = Port(ack=ack)
    _run(task, port)[1]()
    # every request is followed by the wait for its own acknowledgement, before the next one
    asked = [(e[1], X.WHOLE_STEP if e[2] is None else e[2]) for e in port.of("request")]
    assert order == asked


def test_a_failing_pulley_stops_the_task_before_the_step_moves(task):
    cable = task.changes[1][1][0][0]
    port = Port(ack=lambda step, c: X.Ack(False, "jammed") if step == 1 else X.Ack(True))
    session, run = _run(task, port)
    with pytest.raises(X.ReconfigurationFailed) as exc:
        run()
    assert str(exc.value) == (f"step 1: the pulley controllers reported a failure (cable "
                              f"{cable}): jammed")
    assert session.steps_done == 1
    assert len(port.of("setpoint")) == len(task.setpoints[0].samples)
    assert port.of("request")[-1] == ("request", 1, cable)


def test_a_missing_acknowledgement_times_out(task):
    port = Port(ack=lambda step, c: None if step == 2 else X.Ack(True))
    session, run = _run(task, port, ack_timeout=0.5)
    t_asked = []
    orig = port.request_change

    def request_change(step, change, stamp_ns):
        t_asked.append(port.t)
        orig(step, change, stamp_ns)

    port.request_change = request_change
    with pytest.raises(X.AckTimeout, match="no acknowledgement of the cable .* change on "
                       "test/acks within 0.5 s; nothing moved"):
        run()
    assert session.steps_done == 2
    assert 0.5 <= port.t - t_asked[-1] < 0.5 + X.ACK_POLL + 1e-9


def test_pause_holds_at_a_stop_and_resume_shifts_every_later_stamp(task):
    plain = Port()
    _run(task, plain)[1]()
    held = Port(pause=(1, 0.7))
    _run(task, held)[1]()
    a, b = plain.of("setpoint"), held.of("setpoint")
    assert len(a) == len(b)
    n0 = len(task.setpoints[0].samples)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x[2], y[2])        # the same set-points
    shift = [(y[1] - x[1]) * 1e-9 for x, y in zip(a, b)]
    # the pause takes effect at the first sample of step 1 (the platform rests there)
    assert max(abs(d) for d in shift[:n0 + 1]) < 1e-9    # up to the pause: unchanged
    later = np.array(shift[n0 + 1:])
    assert np.ptp(later) < 1e-6                          # after it: all by the same time
    assert 0.7 + X.LEAD - 1e-9 <= later[0] < 0.7 + X.LEAD + X.PAUSE_POLL + 1e-6
    # a stop (empty trajectory), then the rest of the step; feedback PAUSED once
    trajs = [e[3] for e in held.of("trajectory")]
    n1 = len(task.setpoints[1].samples)
    assert trajs[:4] == [n0, n1, 0, n1]
    assert [e[3] for e in held.of("feedback")].count(X.PAUSED) == 1


def test_cancel_takes_effect_at_a_stop(task):
    port = Port(cancel_at=1)
    session, run = _run(task, port)
    with pytest.raises(X.Canceled):
        run()
    assert session.steps_done == 1
    assert len(port.of("setpoint")) == len(task.setpoints[0].samples) + 1
    assert port.of("trajectory")[-1][3] == 0             # the controllers were told to hold


def test_cancel_while_waiting_for_an_acknowledgement(task):
    port = Port(ack=lambda step, c: None if step == 1 else X.Ack(True))
    orig = port.wait_ack

    def wait_ack(step, cable, timeout):
        if step == 1 and port.t > T0 + 5:
            port.cancel = True
        return orig(step, cable, timeout)

    port.wait_ack = wait_ack
    session, run = _run(task, port, ack_timeout=3600.0)
    with pytest.raises(X.Canceled):
        run()
    assert session.steps_done == 1


def test_a_huge_but_finite_pose_is_refused_as_a_non_finite_setpoint(problem):
    """x = 1e308 m is finite, but overflows in the time parameterization: refused by name."""
    path = problem.discretized_path()
    ep = problem.configurations().exit_points([CONFIGS[0]])
    pos = path.positions[:N_EACH].copy()
    pos[2, 0] = 1e308
    lay = PL.layout_plan(pos, np.tile([0.0, 0.0, 0.0, 1.0], (N_EACH, 1)),
                         [(0, N_EACH - 1, list(range(8)), ep[0])], N_EACH, 8)
    with pytest.raises(PL.NonFiniteSetpointError) as exc:
        X.prepare_task(problem, PL.robot_id(problem), lay, CONFIGS[:1],
                       M.MotionLimits.from_problem(problem), 0.01)
    assert exc.value.field.startswith("plan") and "nothing moved" in str(exc.value)
