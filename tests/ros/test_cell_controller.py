"""The cell controller's progress lines (``rcdpr_planner.cell_controller.ProgressLog``), in
process: one line per reconfiguration (configuration before -> after, how many cables move),
not one per pulley-move state; the other changes of state and one line a second stay.

The feedback sequence is the one ``rcdpr.app.execution.ExecutionSession`` sends: every step
starts RECONFIGURING; per cable move a pay-out stream (RECONFIGURING), the request
(WAITING_ACK) and a take-up stream (RECONFIGURING); a supported reconfiguration goes to the
support first and comes back after its moves (SUPPORTING); then the step's motion (MOVING).
"""

from types import SimpleNamespace as NS

from rcdpr_msgs.action import ExecutePlan
from rcdpr_planner.cell_controller import ProgressLog

F = ExecutePlan.Feedback
R, W, MOVE, SUP = F.STATE_RECONFIGURING, F.STATE_WAITING_ACK, F.STATE_MOVING, F.STATE_SUPPORTING


def _plan():
    def step(index, cables):
        return NS(configuration=NS(index=index), changes=[NS(cable=c) for c in cables])
    return NS(steps=[step(5, []), step(7, [0, 3, 6]), step(9, [2])], n_reconfigurations=2,
              path_poses=[None] * 30)


def _feedback(step, first, moves, supported=False):
    out = [(step, first, R)]
    if supported:
        out += [(step, first, SUP)] * 3
    for _ in range(moves or 1):
        out += [(step, first, R)] * 4 + [(step, first, W)] * 3 + [(step, first, R)] * 4
    if supported:
        out += [(step, first, SUP)] * 3
    return out + [(step, first + i, MOVE) for i in range(5)]


def test_one_line_per_reconfiguration_not_per_move_state():
    log = ProgressLog(_plan())
    seq = _feedback(0, 0, 0) + _feedback(1, 10, 3) + _feedback(2, 20, 1, supported=True)
    lines = [line for i, (k, p, s) in enumerate(seq) if (line := log(k, p, s, 0.01 * i))]
    assert lines == [
        "step 0/2 point 0/29: configuration 5, no reconfiguration",
        "step 0/2 point 0/29: moving",
        "step 1/2 point 10/29: reconfiguration 1/2, configuration 5 -> 7, 3 cables move",
        "step 1/2 point 10/29: moving",
        "step 2/2 point 20/29: reconfiguration 2/2, configuration 7 -> 9, 1 cable moves",
        "step 2/2 point 20/29: supporting",
        "step 2/2 point 20/29: supporting",            # coming back from the support
        "step 2/2 point 20/29: moving"]
    assert not any(line.endswith(("reconfiguring", "waiting for ack")) for line in lines)


def test_a_long_wait_is_reported_once_a_second():
    log = ProgressLog(_plan(), period=1.0)
    assert log(1, 10, R, 0.0).endswith("3 cables move")
    assert log(1, 10, W, 0.5) is None                         # a move's state: not said
    assert log(1, 10, W, 1.2) == "step 1/2 point 10/29: waiting for ack"   # still waiting
    assert log(1, 10, W, 1.9) is None and log(1, 10, W, 2.3) is not None
