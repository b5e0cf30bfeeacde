"""Tests of rcdpr.execution.sequencing (statically safe reconfiguration order).

Independent checks:

* every intermediate state is rebuilt here from the exit points (not from the module's column
  bookkeeping) and its feasibility verdict is confirmed by one LP per wrench vertex (scipy
  HiGHS: a tension vector within the bounds that balances the vertex with the attached cables);
* the optimal smallest margin of the DP is confirmed by a brute force over all orders
  (``itertools.permutations``, up to 6 moving cables) on margins from the plain-numpy
  hyperplane-shifting reference :func:`rcdpr.constraints.wrench.capacity_margin_reference`;
* the level verdict (task / weight / supported) is confirmed by a brute force over all orders on
  the LP verdicts of every state.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from rcdpr.constraints import statics, wrench
from rcdpr.errors import ProblemError
from rcdpr.execution.sequencing import (ReconfigurationSequence, sequence_plan,
                                        sequence_reconfiguration)
from rcdpr.model import load_problem

#: Configurations of the outer plan of the reconstruction before the calibration (issue 12:
#: ``--planner exact --h1 10 --h2 0.05``); the property tests hold for any configurations.
PLAN_CONFIGS = (62, 50, 56, 1316, 7316, 7310, 4433, 957, 65, 7311, 4431)


@pytest.fixture(scope="module")
def outer():
    return load_problem("tubular-outer")


@pytest.fixture(scope="module")
def outer_path(outer):
    return outer.discretized_path()


@pytest.fixture(scope="module")
def outer_tmin():
    """The outer robot with tau_min = 200 N: a slack cable (tension 0) is below its bound, so the
    re-tensioned states can be the binding ones."""
    import yaml
    from rcdpr.model import bundled_case_path, parse_problem

    src = bundled_case_path("tubular-outer")
    data = yaml.safe_load(src.read_text())
    data["robot"]["tension_min"] = 200.0
    return parse_problem(data, base_dir=src.parent)


@pytest.fixture(scope="module", params=["outer", "outer_tmin"])
def robot(request):
    return request.getfixturevalue(request.param)


# ----------------------------------------------------------------------------- references
def state_wrench_matrix(problem, pose, rot, old, new, moved, detached=None):
    """W (6, m or m - 1) and bounds of the state: cables in ``moved`` at new, ``detached``
    removed, built from the exit points with the statics module."""
    m = problem.robot.n_cables
    exits = np.array([new[c] if c in moved else old[c] for c in range(m)])
    keep = [c for c in range(m) if c != detached]
    g = statics.cable_geometry(exits[keep], pose, rot, problem.robot.anchors[keep])
    W = statics.wrench_matrix(g.unit, g.r)
    return W, np.asarray(problem.robot.tension_min)[keep], np.asarray(problem.robot.tension_max)[keep]


def lp_feasible(W, lo, hi, vertices) -> bool:
    """A tension vector within [lo, hi] balancing every vertex (eq. 3: W tau = -w_e)."""
    for w in np.atleast_2d(vertices):
        res = linprog(np.zeros(W.shape[1]), A_eq=W, b_eq=-w, bounds=np.column_stack([lo, hi]),
                      method="highs")
        if res.status != 0:
            return False
    return True


def reference_margin(problem, W, lo, hi, vertices) -> float:
    if W.shape[1] < 6:
        return -np.inf
    return float(wrench.capacity_margin_reference(W, lo, hi, vertices, problem.robot.radius_of_gyration))


def order_states(order):
    """The states of an order: (already moved, detached) then the re-tensioned state after
    each move except the last (detached None)."""
    out, done = [], []
    for i, k in enumerate(order):
        move = [(frozenset(done), k)]
        done.append(k)
        if i < len(order) - 1:
            move.append((frozenset(done), None))
        out.append(move)
    return out


def brute_force(problem, pose, rot, old, new, moving, vertices, value):
    """max over all orders of the min over their states of ``value(W, lo, hi)``, memoized per
    state; returns (best, dict order -> min)."""
    memo = {}

    def val(state):
        if state not in memo:
            W, lo, hi = state_wrench_matrix(problem, pose, rot, old, new, state[0], state[1])
            memo[state] = value(W, lo, hi)
        return memo[state]

    per_order = {}
    for order in itertools.permutations(moving):
        per_order[order] = min(min(val(s) for s in move) for move in order_states(order))
    return max(per_order.values()), per_order


def case(outer, outer_path, a, b, q, mask):
    cs = outer.configurations()
    ep = np.asarray(cs.exit_points(np.array([a, b])), float)
    new = np.where(np.asarray(mask, bool)[:, None], ep[1], ep[0])
    return outer_path.positions[q], outer_path.rotations[q], ep[0], new


cases = st.tuples(st.sampled_from(PLAN_CONFIGS), st.sampled_from(PLAN_CONFIGS),
                  st.integers(0, 449), st.lists(st.booleans(), min_size=8, max_size=8))


# ----------------------------------------------------------------------------- the DP
@settings(max_examples=30)
@given(cases)
def test_dp_optimum_equals_brute_force_over_all_orders(robot, outer_path, data):
    outer = robot
    a, b, q, mask = data
    pose, rot, old, new = case(outer, outer_path, a, b, q, mask)
    moving = [c for c in range(8) if mask[c] and not np.allclose(old[c], new[c])]
    if len(moving) > 6:
        moving = moving[:6]
        new = np.where(np.isin(np.arange(8), moving)[:, None], new, old)
    s = sequence_reconfiguration(outer, pose, old, new, rotation=rot)
    assert sorted(s.order) == moving                        # only the cables that move
    if not moving:
        assert s.min_margin == np.inf and s.margins == () and not s.supported
        return
    verts = outer.task.required_wrench_vertices() if s.wrench == "task" else \
        outer.task.weight_wrench()[None, :]
    best, per_order = brute_force(outer, pose, rot, old, new, moving, verts,
                                  lambda W, lo, hi: reference_margin(outer, W, lo, hi, verts))
    if np.isfinite(best):
        assert s.min_margin == pytest.approx(best, rel=1e-9, abs=1e-7)
        assert per_order[s.order] == pytest.approx(best, rel=1e-9, abs=1e-7)   # its own order
    else:
        assert s.min_margin == best
    assert s.min_margin == pytest.approx(min(s.margins), rel=1e-12)
    assert len(s.margins) == len(s.order)


@settings(max_examples=25)
@given(cases)
def test_every_state_verdict_confirmed_by_lp(robot, outer_path, data):
    """Each move's margin is > 0 iff the LP finds tensions for its slack state and for the
    re-tensioned state after it (for the wrench set of the reported level)."""
    outer = robot
    a, b, q, mask = data
    pose, rot, old, new = case(outer, outer_path, a, b, q, mask)
    s = sequence_reconfiguration(outer, pose, old, new, rotation=rot)
    verts = outer.task.required_wrench_vertices() if s.wrench == "task" else \
        outer.task.weight_wrench()[None, :]
    for move, g in zip(order_states(s.order), s.margins):
        if abs(g) < 1e-6:
            continue                                        # on the boundary: no verdict
        ok = all(lp_feasible(*state_wrench_matrix(outer, pose, rot, old, new, *st_), verts)
                 for st_ in move)
        assert ok == (g > 0), (move, g)


def removable_cases():
    """Moves of cables that can each be detached from the old configuration (LP), so that the
    weight and the task levels occur, not only "supported"."""
    return st.tuples(st.sampled_from(PLAN_CONFIGS), st.sampled_from(PLAN_CONFIGS),
                     st.integers(0, 449), st.integers(1, 4), st.randoms(use_true_random=False))


@settings(max_examples=20)
@given(removable_cases())
def test_level_verdict_confirmed_by_lp_brute_force(outer, outer_path, data):
    """The level (task / weight / none) is the first wrench set for which some order has every
    state LP-feasible: brute force over all orders on LP verdicts (up to 4 moving cables)."""
    a, b, q, p, rnd = data
    pose, rot, old, new_all = case(outer, outer_path, a, b, q, [True] * 8)
    w = outer.task.weight_wrench()[None, :]
    detachable = [c for c in range(8) if not np.allclose(old[c], new_all[c])
                  and lp_feasible(*state_wrench_matrix(outer, pose, rot, old, old, set(), c), w)]
    others = [c for c in range(8) if not np.allclose(old[c], new_all[c]) and c not in detachable]
    pick = (detachable + rnd.sample(others, len(others)))[:p]
    mask = np.isin(np.arange(8), pick)
    new = np.where(mask[:, None], new_all, old)
    s = sequence_reconfiguration(outer, pose, old, new, rotation=rot)
    if not pick:
        assert s.order == ()
        return
    verdict = "none"
    for level, verts in (("task", outer.task.required_wrench_vertices()), ("weight", w)):
        best, _ = brute_force(outer, pose, rot, old, new, sorted(pick), verts,
                              lambda W, lo, hi: 1.0 if lp_feasible(W, lo, hi, verts) else -1.0)
        if best > 0:
            verdict = level
            break
    # margins within 1e-6 of 0 have no reliable LP verdict; none occurred on these cases
    assert abs(s.min_margin) > 1e-6 and abs(s.task_min_margin) > 1e-6
    assert s.wrench == verdict
    assert s.supported == (verdict == "none")


def test_levels_occur_on_the_bundled_robot(outer, outer_path):
    """Hand-picked moves give each of the three levels (LP-confirmed by the tests above)."""
    got = {}
    # picked by a seeded random search (numpy seed 0) over pairs of configurations both feasible
    # at a point q of the bundled outer path: the first move found of each level
    for a, b, q, moved in ((7778, 7776, 338, [0, 2, 4, 6]), (899, 1400, 442, list(range(8))),
                           (7794, 9234, 285, [0, 1, 2, 3])):
        mask = np.isin(np.arange(8), moved)
        pose, rot, old, new = case(outer, outer_path, a, b, q, mask)
        s = sequence_reconfiguration(outer, pose, old, new, rotation=rot)
        got[s.wrench] = s
        assert sorted(s.order) == moved
    assert set(got) == {"task", "weight", "none"}
    assert got["none"].supported and not got["task"].supported and not got["weight"].supported
    assert got["task"].min_margin > 0 and got["task"].task_min_margin == got["task"].min_margin
    assert got["weight"].task_min_margin <= 0 < got["weight"].min_margin
    assert got["none"].min_margin <= 0


def test_first_reconfiguration_of_the_outer_plan_must_be_supported(outer, outer_path):
    """C62 -> C50 at point 7 (step 1 of an outer plan of the reconstruction before the
    calibration): cables 4-7 move (v3); in every order some intermediate state is LP-infeasible
    even for the weight."""
    pose, rot, old, new = case(outer, outer_path, 62, 50, 7, [True] * 8)
    s = sequence_reconfiguration(outer, pose, old, new, rotation=rot)
    assert sorted(s.order) == [4, 5, 6, 7]
    assert s.supported and s.wrench == "none" and s.min_margin < 0
    w = outer.task.weight_wrench()[None, :]
    best, _ = brute_force(outer, pose, rot, old, new, [4, 5, 6, 7], w,
                          lambda W, lo, hi: 1.0 if lp_feasible(W, lo, hi, w) else -1.0)
    assert best < 0


def test_lengths_are_the_inverse_kinematics_before_and_after(outer, outer_path):
    pose, rot, old, new = case(outer, outer_path, 62, 50, 7, [True] * 8)
    s = sequence_reconfiguration(outer, pose, old, new, rotation=rot)
    b = pose + outer.robot.anchors @ rot.T
    np.testing.assert_allclose(s.lengths_old, np.linalg.norm(old - b, axis=1), rtol=1e-12)
    np.testing.assert_allclose(s.lengths_new, np.linalg.norm(new - b, axis=1), rtol=1e-12)
    unmoved = [c for c in range(8) if c not in s.order]
    np.testing.assert_array_equal(s.lengths_old[unmoved], s.lengths_new[unmoved])


def test_nothing_moves(outer, outer_path):
    pose, rot, old, _ = case(outer, outer_path, 62, 50, 7, [False] * 8)
    s = sequence_reconfiguration(outer, pose, old, old.copy(), rotation=rot)
    assert s.order == () and s.margins == () and s.min_margin == np.inf and not s.supported
    d = s.to_dict()
    assert d["order"] == [] and d["min_margin"] is None and d["supported"] is False


def test_seven_cable_states_use_the_kernel_with_rank_handling(outer, outer_path):
    """m - 1 = 7 columns: the fast kernel equals the reference; a rank-5 W gives -inf."""
    pose, rot, old, new = case(outer, outer_path, 7310, 1316, 447, [True] * 8)
    r = outer.robot
    for k in range(8):
        W, lo, hi = state_wrench_matrix(outer, pose, rot, old, new, {1, 4}, k)
        verts = outer.task.required_wrench_vertices()
        fast = wrench.capacity_margin(W, lo, hi, verts, r.radius_of_gyration)
        assert fast == pytest.approx(reference_margin(outer, W, lo, hi, verts), rel=1e-9, abs=1e-7)
    flat = W.copy()
    flat[:, 6] = flat[:, 0] + flat[:, 1]
    flat[5, :] = 0.0                                            # rank 5
    assert wrench.capacity_margin(flat, lo, hi, verts, r.radius_of_gyration) == -np.inf


def test_a_six_cable_robot_is_always_supported(outer, outer_path):
    """m = 6: a slack cable leaves 5, never wrench feasible in 6 DoF (rank < 6)."""
    from rcdpr.model import parse_problem
    import yaml
    from rcdpr.model import bundled_case_path

    src = bundled_case_path("tubular-outer")
    data = yaml.safe_load(src.read_text())
    data["robot"]["anchors"] = data["robot"]["anchors"][:6]
    data["layout"]["exit_points"] = data["layout"]["exit_points"][:6]
    for k in ("tension_min", "tension_max"):
        if isinstance(data["robot"].get(k), list):
            data["robot"][k] = data["robot"][k][:6]
    six = parse_problem(data, base_dir=src.parent)
    ep = six.configurations().exit_points(np.array([62, 50]))
    s = sequence_reconfiguration(six, outer_path.positions[7], ep[0], ep[1])
    assert s.supported and all(g == -np.inf for g in s.margins)


# ----------------------------------------------------------------------------- plans
def test_sequence_plan_one_per_reconfiguration_at_the_hand_over_points(outer, outer_path):
    steps = [{"first": 0, "last": 6, "config": 62}, {"first": 7, "last": 12, "config": 50},
             {"first": 13, "last": 449, "config": 56}]
    seqs = sequence_plan(outer, {"steps": steps})
    assert len(seqs) == 2 and all(isinstance(s, ReconfigurationSequence) for s in seqs)
    cs = outer.configurations()
    for s, (q, a, b) in zip(seqs, ((7, 62, 50), (13, 50, 56))):
        ep = cs.exit_points(np.array([a, b]))
        ref = sequence_reconfiguration(outer, outer_path.positions[q], ep[0], ep[1])
        assert s.order == ref.order and s.margins == ref.margins and s.wrench == ref.wrench
    assert sequence_plan(outer, {"steps": [{"first": 0, "last": 449, "config": 62}]}) == []


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("kw, field", [
    (dict(pose=[0.0, 0.0]), "pose"),
    (dict(pose=[np.nan, 0.0, 0.0]), "pose"),
    (dict(exit_old=np.zeros((7, 3))), "exit_old"),
    (dict(exit_new=np.full((8, 3), np.inf)), "exit_new"),
    (dict(wrench_set=np.zeros((2, 5))), "wrench_set"),
    (dict(rotation=2 * np.eye(3)), "rotation"),
])
def test_bad_input_names_the_field(outer, outer_path, kw, field):
    pose, rot, old, new = case(outer, outer_path, 62, 50, 7, [True] * 8)
    args = dict(pose=pose, exit_old=old, exit_new=new)
    args.update({k: v for k, v in kw.items() if k in args})
    extra = {k: v for k, v in kw.items() if k not in args}
    with pytest.raises(ProblemError) as e:
        sequence_reconfiguration(outer, args["pose"], args["exit_old"], args["exit_new"],
                                 extra.get("wrench_set"), rotation=extra.get("rotation"))
    assert e.value.field == field


def test_bad_plan_names_the_field(outer):
    with pytest.raises(ProblemError) as e:
        sequence_plan(outer, {"steps": [{"first": 0, "last": 5, "config": 62},
                                        {"first": 7, "last": 449, "config": 50}]})
    assert e.value.field.startswith("plan.steps")
    with pytest.raises(ProblemError) as e:
        sequence_plan(outer, {"steps": [{"first": 0, "last": 449, "config": 10 ** 6}]})
    assert e.value.field.startswith("plan.steps")


# ----------------------------------------------------------------------------- pay-out states
def ramp_state_lp(problem, pose, rot, old, new, moved, cable, at_new, sigma, vertices) -> bool:
    """LP: the state of a winch ramp of ``cable`` (at its old or new exit point) with its
    tension fixed at ``sigma`` [N], the others within their bounds, balances every vertex."""
    moved = set(moved) | ({cable} if at_new else set())
    W, lo, hi = state_wrench_matrix(problem, pose, rot, old, new, moved)
    lo, hi = lo.astype(float).copy(), hi.astype(float).copy()
    lo[cable] = hi[cable] = sigma
    return lp_feasible(W, lo, hi, vertices)


def max_tension_lp(problem, pose, rot, old, new, moved, cable, w) -> float:
    """Largest tension of ``cable`` in the attached state ``moved`` that balances ``w``."""
    W, lo, hi = state_wrench_matrix(problem, pose, rot, old, new, set(moved))
    c = np.zeros(W.shape[1])
    c[cable] = -1.0
    res = linprog(c, A_eq=W, b_eq=-w, bounds=np.column_stack([lo, hi]), method="highs")
    return float(-res.fun) if res.status == 0 else -np.inf


def check_ramp_states(outer, pose, rot, old, new) -> int:
    """rcdpr.execution.pulley_move: while cable c's winch pays out (at its old exit point) or
    takes up (at its new one) its tension sigma runs between its value in the attached state
    and 0; every such state is LP-feasible whenever the sequencing accepted the move (slack
    state > 0) and the attached state at that end is feasible — checked at 4 tensions from 0 to
    the largest the attached state admits, per wrench vertex. Returns the states checked."""
    s = sequence_reconfiguration(outer, pose, old, new, rotation=rot)
    verts = outer.task.required_wrench_vertices() if s.wrench == "task" else \
        outer.task.weight_wrench()[None, :]
    done, checked = [], 0
    for c, g in zip(s.order, s.margins):
        if g > 1e-6:
            for at_new, moved in ((False, list(done)), (True, done + [c])):
                for w in np.atleast_2d(verts):
                    top = max_tension_lp(outer, pose, rot, old, new, moved, c, w)
                    if not np.isfinite(top):
                        continue                   # that end itself infeasible: no claim
                    for sigma in np.linspace(0.0, top, 4):
                        assert ramp_state_lp(outer, pose, rot, old, new, done, c, at_new,
                                             sigma, w[None, :]), (c, at_new, sigma)
                        checked += 1
        done.append(c)
    return checked


@settings(max_examples=6, deadline=None)
@given(cases)
def test_every_payout_and_takeup_state_confirmed_by_lp(robot, outer_path, data):
    a, b, q, mask = data
    check_ramp_states(robot, *case(robot, outer_path, a, b, q, mask))


def test_ramp_states_of_a_task_and_a_weight_level_move_confirmed_by_lp(outer, outer_path):
    for a, b, q, moved in ((719, 7310, 437, [0, 1, 2, 3, 4, 6, 7]), (719, 59, 310, [3])):
        pose, rot, old, new = case(outer, outer_path, a, b, q, np.isin(np.arange(8), moved))
        assert check_ramp_states(outer, pose, rot, old, new) >= 4 * 2


# ----------------------------------------------------------------------------- many cables
def test_beam_search_is_the_dp_when_wide_and_bounded_when_narrow(outer, outer_path, monkeypatch):
    from rcdpr.execution import sequencing as S

    pose, rot, old, new = case(outer, outer_path, 899, 1400, 442, [True] * 8)   # 8 cables move
    exact = sequence_reconfiguration(outer, pose, old, new, rotation=rot)
    p = len(exact.order)
    assert exact.search == "exact" and p >= 6
    W_old, W_new, _, _ = S.state_matrices(outer, pose, old, new, rot)
    moving = sorted(exact.order)
    w = outer.task.weight_wrench()[None, :]                # the level of this case
    assert exact.wrench == "weight"
    dp = S.best_order(*S._margins(outer, W_old, W_new, moving, w))
    wide = S.beam_order(outer, W_old, W_new, moving, w, width=70)   # >= C(8, 4): every subset
    assert wide[0] == dp[0] and wide[1] == pytest.approx(dp[1]) and wide[2] == pytest.approx(dp[2])
    assert tuple(moving[b] for b in wide[0]) == exact.order
    # narrow: at most max_evaluations margins per level, the margins reported are evaluated
    calls = []
    real = S.wrench.capacity_margin

    def counting(W, *args, **kw):
        calls.append(np.shape(W)[0] if np.ndim(W) == 3 else 1)
        return real(W, *args, **kw)

    monkeypatch.setattr(S.wrench, "capacity_margin", counting)
    seen = []
    narrow = sequence_reconfiguration(outer, pose, old, new, rotation=rot, max_evaluations=150,
                                      progress=seen.append)
    levels = 1 if narrow.wrench == "task" else 2
    assert narrow.search == f"beam:{150 // (p * (p + 1)) or 1}"
    assert sum(calls) <= levels * 150
    assert narrow.min_margin <= exact.min_margin + 1e-9
    done = [u.done for u in seen]                 # one stage, a layer at a time, to the end
    assert {u.stage for u in seen} == {"reconfiguration order search"}
    assert done == sorted(done) and done[-1] == seen[-1].total == levels * p
    assert len(set(done)) == levels * p + 1
    monkeypatch.undo()
    verts = outer.task.required_wrench_vertices() if narrow.wrench == "task" else \
        outer.task.weight_wrench()[None, :]
    done = []
    for c, g in zip(narrow.order, narrow.margins):
        W, lo, hi = state_wrench_matrix(outer, pose, rot, old, new, set(done), c)
        ref = reference_margin(outer, W, lo, hi, verts)
        done.append(c)
        if len(done) < p:
            W, lo, hi = state_wrench_matrix(outer, pose, rot, old, new, set(done))
            ref = min(ref, reference_margin(outer, W, lo, hi, verts))
        assert g == pytest.approx(ref, rel=1e-9, abs=1e-7)
