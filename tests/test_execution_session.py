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

from portutil import SimClock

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


class Port(SimClock):
    """An ExecutionPort that records every call, with a simulated clock."""

    ack_topic = "test/acks"

    def __init__(self, ack=lambda step, cable: X.Ack(True), pause=None, cancel_at=None):
        super().__init__(T0)
        self.ack, self.pause, self.cancel_at = ack, pause, cancel_at
        self.events, self.cancel, self.pause_end = [], False, -1.0
        self.setpoint_steps = set()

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

    def request_support(self, step, where):
        self.events.append(("support", step, where))

    def wait_support(self, step, timeout):
        return X.Ack(True)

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


def streamed(task):
    """``[(step, StepSetpoints)]`` in the order the session streams them: per step its
    reconfiguration (support approach, each move's pay-out and take-up, the return), then the
    step's own set-points."""
    out = []
    for k, sp in enumerate(task.setpoints):
        rec = task.reconfigurations[k]
        if rec is not None:
            if rec.detour is not None and rec.detour.approach is not None:
                out.append((k, PL.StepSetpoints(rec.detour.approach, rec.detour_tensions[0])))
            for pay, take in rec.ramps:
                out += [(k, pay), (k, take)]
            if rec.detour is not None and rec.detour.back is not None:
                out.append((k, PL.StepSetpoints(rec.detour.back, rec.detour_tensions[1])))
        out.append((k, sp))
    return out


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
    # the set-points: exactly task_setpoints' and the reconfigurations' ramps, stamped when due
    sps = port.of("setpoint")
    blocks = streamed(task)
    assert len(sps) == sum(len(sp.samples) for _, sp in blocks)
    assert len(blocks) > len(task.setpoints)
    i = 0
    for k, (_, sp) in enumerate(blocks):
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
    # continuous across every reconfiguration: no cable steps more than v_c dt
    q = np.array([e[3] for e in sps])
    assert np.abs(np.diff(q, axis=0)).max() <= task.motion.limits.cable_speed * 0.01 + 1e-9
    states = [e[3] for e in port.of("feedback")]
    assert X.PAUSED not in states and states.count(X.RECONFIGURING) >= 3
    # the test's pulleys acknowledge at once: the reconfiguration time is the ramps' and the
    # detours' (every streamed block starts LEAD after it is published)
    recs = [r for r in task.reconfigurations if r is not None]
    ramps = sum(r.planned_time - sum(mv.travel_time for mv in r.moves) for r in recs)
    n_blocks = len(blocks) - len(task.setpoints)
    assert ramps <= session.reconfiguration_time <= ramps + n_blocks * (X.LEAD + 0.01) + 1e-6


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
    # step 0, then step 1's reconfiguration up to the first pay-out (the pulley failed)
    blocks = streamed(task)
    upto = next(i for i, (k, sp) in enumerate(blocks)
                if sp is task.reconfigurations[1].ramps[0][0])
    assert len(port.of("setpoint")) == sum(len(sp.samples) for _, sp in blocks[:upto + 1])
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
    travel = task.reconfigurations[2].moves[0].travel_time
    with pytest.raises(X.AckTimeout, match="no acknowledgement of the cable .* change on "
                       "test/acks within .* s; the pulley did not move, its cable paid out to"):
        run()
    assert session.steps_done == 2
    assert 0.5 + travel <= port.t - t_asked[-1] < 0.5 + travel + X.ACK_POLL + 1e-9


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
    # the pause takes effect at the first sample streamed in step 1 (at rest: the start of its
    # reconfiguration)
    assert max(abs(d) for d in shift[:n0 + 1]) < 1e-9    # up to the pause: unchanged
    later = np.array(shift[n0 + 1:])
    assert np.ptp(later) < 1e-6                          # after it: all by the same time
    assert 0.7 + X.LEAD - 1e-9 <= later[0] < 0.7 + X.LEAD + X.PAUSE_POLL + 1e-6
    # a stop (empty trajectory), then the rest of the first block of step 1; PAUSED once
    trajs = [e[3] for e in held.of("trajectory")]
    n1 = len(next(sp for k, sp in streamed(task) if k == 1).samples)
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


@pytest.fixture(scope="module")
def supported_task(problem, task):
    """The task with a support declared 0.3 m below each hand-over pose that needs one."""
    lay = task.layout
    need = [k for k, r in enumerate(task.reconfigurations) if r is not None and r.supported]
    assert need, "the test plan has no reconfiguration that needs a supported platform"
    supports = [lay.positions[lay.first[k]] - [0.0, 0.0, 0.3] for k in need]
    # the hand-made plan's hand-over poses are not collision-free: wrench feasibility only
    from rcdpr.constraints.evaluate import ConstraintSettings
    t = X.prepare_task(problem, PL.robot_id(problem), lay, CONFIGS, task.motion.limits, 0.01,
                       supports=supports,
                       constraints=ConstraintSettings(("wrench_feasibility",)))
    assert all(t.reconfigurations[k].detour.support is not None for k in need)
    return t, need, supports


def test_a_supported_reconfiguration_waits_at_the_support_while_the_pulleys_move(
        supported_task):
    task, need, supports = supported_task
    asked = []

    class SupportPort(Port):
        def request_support(self, step, where):
            asked.append((step, self.t, np.array(self.last_position)))
            super().request_support(step, where)

        def publish_setpoint(self, stamp_ns, position, quaternion, q, v, tension):
            self.last_position = np.array(position)
            super().publish_setpoint(stamp_ns, position, quaternion, q, v, tension)

        def request_change(self, step, change, stamp_ns):
            # every pulley moves with the platform at the support, after its confirmation
            if change is not None and step in need:
                assert change.supported and asked and asked[-1][0] == step
                np.testing.assert_allclose(self.last_position,
                                           task.reconfigurations[step].detour.support, atol=1e-9)
            super().request_change(step, change, stamp_ns)

    port = SupportPort()
    session, run = _run(task, port)
    run()
    assert [a[0] for a in asked] == need
    for step, _, pos in asked:                       # at the nearest support when asked
        q = task.layout.positions[task.layout.first[step]]
        nearest = supports[int(np.argmin(np.linalg.norm(np.array(supports) - q, axis=1)))]
        np.testing.assert_allclose(pos, nearest, atol=1e-9)
    assert all("at the support" in e[2] for e in port.of("support"))
    assert X.SUPPORTING in [e[3] for e in port.of("feedback")]
    q = np.array([e[3] for e in port.of("setpoint")])
    assert np.abs(np.diff(q, axis=0)).max() <= task.motion.limits.cable_speed * 0.01 + 1e-9
    # the platform returns to the path: step k starts at its hand-over pose
    assert session.steps_done == 3


@pytest.mark.parametrize("answer, error, text", [
    (None, X.SupportTimeout, "no confirmation that the platform is supported at the support"),
    (X.Ack(False, "fixture occupied"), X.NoSupport, "fixture occupied")])
def test_no_support_confirmation_stops_before_any_pulley_moves(supported_task, answer, error,
                                                               text):
    task, need, _ = supported_task
    port = Port()
    port.wait_support = lambda step, timeout: (port.sleep(timeout), answer)[1]
    session, run = _run(task, port, support_timeout=2.0)
    with pytest.raises(error, match=text):
        run()
    assert session.steps_done == need[0]
    assert not [e for e in port.of("request") if e[1] == need[0]]     # no pulley asked to move


def test_without_a_declared_support_it_asks_at_the_hand_over_pose(task):
    need = [k for k, r in enumerate(task.reconfigurations) if r is not None and r.supported]
    port = Port()
    _run(task, port)[1]()
    assert [e[1] for e in port.of("support")] == need
    assert all("hand-over pose" in e[2] for e in port.of("support"))
    assert any("no declared support is reachable" in e[2] for e in port.of("log"))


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


def test_the_fake_ports_share_one_simulated_clock():
    """Every fake port's clock is portutil.SimClock's: no test defines its own ``now_ns`` /
    ``monotonic`` / ``sleep`` again."""
    import ast
    from pathlib import Path

    found = []
    for f in sorted(Path(__file__).parent.rglob("*.py")):
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ClassDef) and len({"now_ns", "monotonic", "sleep"} & {
                    n.name for n in node.body if isinstance(n, ast.FunctionDef)}) >= 2:
                found.append(f"{f.name}:{node.name}")
    assert found == ["portutil.py:SimClock"]
    assert issubclass(Port, SimClock)


def test_stamps_keep_ns_intervals_on_an_epoch_clock(task):
    """At an epoch-sized clock (~1.8e9 s, where a float of seconds resolves ~0.24 us) the
    intervals between consecutive stamps of a block are its sample intervals to the ns,
    also the few-us ones before a winch ramp's last sample."""
    port = Port()
    port.t = 1_797_946_378.0
    _run(task, port)[1]()
    stamps = np.array([e[1] for e in port.of("setpoint")], dtype=np.int64)
    i = 0
    for _, sp in streamed(task):
        t = sp.samples.time
        got = np.diff(stamps[i:i + len(t)])
        assert np.all(np.abs(got - np.diff(np.round(t * 1e9))) <= 1), (got, np.diff(t))
        i += len(t)
