r"""Statically safe reconfiguration sequencing (beyond the paper).

The paper (§3.9, eq. 17) treats a reconfiguration as one event: all exit points that differ
between ``C_k`` and ``C_k'`` jump at once at the hand-over point. Physically a pulley is moved
with its cable slack, one at a time (Trautwein, Dietrich, Pott, Verl, "Strategy for
topological reconfiguration of CDPRs", ASME J. Mechanisms Robotics, orders cable removal and
addition so that the platform stays stable). While cable ``k`` is moved, the platform hangs on
the other ``m - 1`` cables: those already moved at their new exit points, the rest at their
old ones. This module chooses the order of the moving cables that keeps the platform wrench
feasible (eq. 6, §3.5.1) in every such intermediate state, and among those the order whose
smallest intermediate capacity margin (eq. 19 with eqs. 20-21) is largest.

States and margins (at the hand-over pose, orientation fixed)
-------------------------------------------------------------
For the set ``M`` of moving cables (``p = |M| <= m``) and ``S ⊆ M`` the cables already moved:

* *slack state* ``(S, k)``, ``k ∈ M \ S``: cable ``k`` removed from the wrench matrix of
  eq. 3 (its column and its tension bounds dropped), the cables of ``S`` at their new exit
  points, every other cable at its old one: ``W`` is ``6 x (m - 1)``.
* *re-tensioned state* ``S`` (``∅ ≠ S ≠ M``): every cable attached, those of ``S`` at their new
  exit points. ``S = ∅`` / ``S = M`` are the old / new configurations, whose feasibility at
  the hand-over point is the planner's (Corollary 2) and is not part of the sequence.

Moving cable ``k`` after ``S`` passes through ``(S, k)`` and then ``S ∪ {k}``; its margin is
``g(S, k) = min(S_slack(S, k), S_attached(S ∪ {k}))`` (the second term dropped for the last
move). With ``tau_min = 0`` (the bundled cases) the second term never binds while the first is
positive: the zonotope with the extra generator ``[0, tau_max_k] w_k`` contains the one without
it, so its boundary is at least as far from any interior point. It is kept for general
``tau_min > 0``, where a slack cable (tension 0) is *below* its bound and the attached state can
be worse.

The capacity margin is the existing kernel :func:`rcdpr.constraints.wrench.capacity_margin` (it accepts
any ``m >= 6`` columns; ``rank W < 6`` gives ``-inf``). With ``m - 1 < 6`` cables the slack
states are never wrench feasible in 6 DoF and get ``-inf`` without a call.

Order (max-min path over the subset lattice)
--------------------------------------------
``best(∅) = +inf``, ``best(S) = max_{k ∈ S} min(best(S \ {k}), g(S \ {k}, k))``: a dynamic
program over the ``2^p`` subsets (``p <= 8``: 256 states, ``p 2^(p-1) = 1024`` slack and 254
re-tensioned margins, all batched into ``p + 1`` kernel calls). ``best(M)`` is the largest
achievable smallest margin, the argmax predecessors give the order (ties: of the cables
that could move last, the lowest index does, so equal margins list the cables from the highest
index down, e.g. ``5 4 3 2 1 0``). ``tests/test_sequencing.py`` compares it with a brute force over all ``p!``
orders.

Many moving cables: the DP evaluates ``p 2^(p-1) + 2^p - 2`` margins (p = 12: 28,670; p = 16:
589,822, minutes at m = 16). Time and memory are bounded per wrench level by
``max_evaluations`` (default ``DEFAULT_MAX_EVALUATIONS``) and by ``max_seconds`` over the cost
of one margin timed on the reconfiguration's own states (``DEFAULT_MAX_SECONDS``; measured on
the 12-cable user cell with the reference kernel: 5.5 ms a margin at m = 12, 2.1 ms at m = 11,
so the exact DP took 163 s there): above it a beam search over the same lattice
(:func:`beam_order`, width ``evaluations // (p (p + 1))``: p = 16 keeps 110 subsets a layer
within 30,000 evaluations) replaces the DP; ``ReconfigurationSequence.search`` says which ran. The beam's margins are
evaluated, not estimated, so a positive smallest margin still certifies its order; only the
optimality of the order is given up (it may report "supported" where a wider search would
not).

Pulley moves: each move is the pay-out / travel / take-up motion of
:mod:`rcdpr.execution.pulley_move`; its intermediate states (cable tension between its value
in the attached state and 0) are covered by the slack and re-tensioned states checked here
(the argument is in that module).

Wrench sets, tried in turn (``ReconfigurationSequence.wrench``):

1. ``"task"`` -- the required wrench set of the task (weight + process-wrench box, eqs. 1-2),
   or the ``wrench_set`` vertices given by the caller;
2. ``"weight"`` -- the weight alone (a degenerate wrench set of one vertex, ``w_g``): the process
   is paused during the reconfiguration but the platform holds itself;
3. ``"none"`` -- no order keeps even the weight: ``supported = True``, "the platform must be
   supported" (e.g. by a fixture or a crane) while the pulleys move. The order and margins
   reported are then the max-min ones for the weight.

A level is accepted when its best smallest margin is ``> 0`` (the sign convention of
:func:`rcdpr.constraints.wrench.capacity_margin` and of the feasibility map).

During the move of cable ``k`` its winch goes from ``|A_old - B|`` to ``|A_new - B|``
(``lengths_old``, ``lengths_new``, inverse kinematics of §2.1 at the hand-over pose) through a
slack pay-out (:mod:`rcdpr.execution.pulley_move`); the platform does not move.
"""

from __future__ import annotations

from typing import Optional

import numpy as np
from numpy.typing import ArrayLike

from rcdpr.constraints import statics, wrench
from rcdpr.planning.costs import moved_cables
from rcdpr.planning.plan_check import ReconfigurationSequence   # the record (planning layer)
from rcdpr.planning.steps import point_configs, steps_of
from rcdpr.errors import ProblemError
from rcdpr.constraints.validation import as_float_array
from rcdpr.progress import Tracker

__all__ = ["ReconfigurationSequence", "sequence_reconfiguration", "sequence_plan",
           "state_matrices", "best_order", "beam_order", "exact_evaluations", "handovers",
           "WRENCH_LEVELS"]

#: Wrench sets tried in turn; ``"none"`` means the platform must be supported.
WRENCH_LEVELS = ("task", "weight", "none")
#: Margin evaluations allowed per wrench level: the exact DP runs while it needs no more
#: (:func:`exact_evaluations`: p = 12 needs 28,670), above it the beam search with the width that
#: fits (p = 16: width 110, at most 29,920). At ~80 us a margin at m = 12 this is ~2.4 s a level.
DEFAULT_MAX_EVALUATIONS = 30_000
#: Time allowed per wrench level [s]: the evaluations allowed are also bounded by this over the
#: cost of one margin measured on the reconfiguration's own states (a margin costs 2 us at
#: m = 8 with the compiled kernels, milliseconds where the reference runs).
DEFAULT_MAX_SECONDS = 10.0
#: Largest number of moving cables (bitmasks are int64; the cable count itself is bounded by
#: the wrench kernels).
MAX_MOVING = 62


# ------------------------------------------------------------------------------ validation
def _points(x, name: str, m: int) -> np.ndarray:
    a = as_float_array(x, name)
    if a.shape != (m, 3):
        raise ProblemError(name, f"expected shape ({m}, 3) (one exit point per cable, m = {m}), "
                                 f"got {a.shape}")
    return a


def _vertices(wrench_set, problem) -> np.ndarray:
    if wrench_set is None:
        return np.asarray(problem.task.required_wrench_vertices(), float)
    v = as_float_array(wrench_set, "wrench_set")
    if v.shape == (6,):
        v = v[None, :]
    if v.ndim != 2 or v.shape[1] != 6 or v.shape[0] < 1:
        raise ProblemError("wrench_set", f"expected vertices of shape (n_v >= 1, 6) [N, N m], "
                                         f"got {v.shape}")
    return v


def _rotation(rotation, problem) -> np.ndarray:
    if rotation is None:
        return np.asarray(problem.task.rotation, float)
    r = as_float_array(rotation, "rotation")
    if r.shape != (3, 3):
        raise ProblemError("rotation", f"expected shape (3, 3), got {r.shape}")
    if np.abs(r.T @ r - np.eye(3)).max() > 1e-6 or np.linalg.det(r) < 0:
        raise ProblemError("rotation", "is not a rotation matrix")
    return r


# ------------------------------------------------------------------------------ the states
def state_matrices(problem, pose, exit_old, exit_new, rotation=None):
    """Wrench matrices (eq. 3) of the old and new configuration at the hand-over pose.

    Parameters
    ----------
    problem : rcdpr.model.Problem
    pose : array_like, shape (3,)
        Platform position ``t`` [m].
    exit_old, exit_new : array_like, shape (m, 3)
        Exit points before / after [m].
    rotation : array_like, shape (3, 3), optional
        Platform orientation; default the task's.

    Returns
    -------
    W_old, W_new : ndarray, shape (6, m)
        Column ``i`` is the unit wrench of cable ``i`` at its old / new exit point.
    lengths_old, lengths_new : ndarray, shape (m,)
        ``|A - B|`` [m].
    """
    m = problem.robot.n_cables
    t = as_float_array(pose, "pose")
    if t.shape != (3,):
        raise ProblemError("pose", f"expected a platform position of shape (3,) [m], got {t.shape}")
    a_old = _points(exit_old, "exit_old", m)
    a_new = _points(exit_new, "exit_new", m)
    rot = _rotation(rotation, problem)
    g = statics.cable_geometry(np.stack([a_old, a_new]), t, rot, problem.robot.anchors)
    zero = np.flatnonzero(g.length.min(axis=0) <= statics.MIN_CABLE_LENGTH)
    if zero.size:
        raise ProblemError("pose", f"cable {int(zero[0])} has zero length at this pose (exit "
                                   "point on the platform anchor)")
    W = statics.wrench_matrix(g.unit, g.r)
    return W[0], W[1], g.length[0], g.length[1]


def _subset_columns(W_old, W_new, moving, S):
    """``6 x m`` matrix with the cables of subset ``S`` (bitmask over ``moving``) at new."""
    W = W_old.copy()
    for b, c in enumerate(moving):
        if S >> b & 1:
            W[:, c] = W_new[:, c]
    return W


def _attached_margins(problem, W_old, W_new, moving, subsets, vertices) -> np.ndarray:
    """Margin of the re-tensioned state of each bitmask in ``subsets`` (``+inf`` for ``∅`` and
    ``M``, which are not intermediate states), batched in one kernel call.
    """
    robot = problem.robot
    lo, hi = np.asarray(robot.tension_min, float), np.asarray(robot.tension_max, float)
    full_mask = (1 << len(moving)) - 1
    subsets = np.asarray(subsets, dtype=np.int64)
    out = np.full(subsets.shape[0], np.inf)
    inner = np.flatnonzero((subsets != 0) & (subsets != full_mask))
    if inner.size:
        W = np.stack([_subset_columns(W_old, W_new, moving, int(S)) for S in subsets[inner]])
        out[inner] = wrench.capacity_margin(W, lo, hi, vertices, float(robot.radius_of_gyration))
    return out


def _slack_margins(problem, W_old, W_new, moving, subsets, b: int, vertices) -> np.ndarray:
    """Margin of the slack states ``(S, moving[b])`` for the bitmasks ``subsets`` (``b ∉ S``),
    batched in one kernel call; ``-inf`` with fewer than 6 cables left.
    """
    robot = problem.robot
    lo, hi = np.asarray(robot.tension_min, float), np.asarray(robot.tension_max, float)
    m, c = W_old.shape[1], moving[b]
    subsets = np.asarray(subsets, dtype=np.int64)
    if m - 1 < 6 or subsets.size == 0:
        return np.full(subsets.shape[0], -np.inf)                   # rank < 6: -inf
    keep = np.r_[0:c, c + 1:m]
    W = np.stack([_subset_columns(W_old, W_new, moving, int(S))[:, keep] for S in subsets])
    return wrench.capacity_margin(np.ascontiguousarray(W), lo[keep], hi[keep], vertices,
                                  float(robot.radius_of_gyration))


def _margins(problem, W_old, W_new, moving, vertices):
    """Slack and re-tensioned margins of every state, batched per detached cable.

    Returns
    -------
    slack : ndarray, shape (2^p, p)
        ``slack[S, b]`` = margin with cable ``moving[b]`` detached after ``S`` (``-inf`` /
        unused where ``b ∈ S``).
    attached : ndarray, shape (2^p,)
        Margin with every cable attached and ``S`` at the new exit points (``+inf`` for
        ``S = ∅`` and ``S = M``, which are not intermediate states).
    """
    p = len(moving)
    n_s = 1 << p
    attached = _attached_margins(problem, W_old, W_new, moving, np.arange(n_s), vertices)
    slack = np.full((n_s, p), -np.inf)
    for b in range(p):
        S = np.flatnonzero((np.arange(n_s) >> b & 1) == 0)      # cable b not moved yet
        slack[S, b] = _slack_margins(problem, W_old, W_new, moving, S, b, vertices)
    return slack, attached


def best_order(slack: np.ndarray, attached: np.ndarray):
    """Max-min order over the subset lattice (module docstring).

    Parameters
    ----------
    slack : ndarray, shape (2^p, p)
        ``slack[S, b]``: margin while cable ``b`` is detached after the cables of bitmask ``S``.
    attached : ndarray, shape (2^p,)
        Margin of the re-tensioned state ``S`` (``+inf`` where not an intermediate state).

    Returns
    -------
    order : list of int
        Positions ``b`` (``0..p-1``) in moving order.
    margins : list of float
        ``g`` of each move.
    best : float
        ``min(margins)`` (``+inf`` for ``p = 0``).
    """
    n_s, p = slack.shape
    best = np.full(n_s, -np.inf)
    pred = np.full(n_s, -1, dtype=np.intp)
    best[0] = np.inf
    for S in range(1, n_s):                       # S \ {b} < S: predecessors are final
        for b in range(p):
            if S >> b & 1:
                T = S ^ (1 << b)
                v = min(best[T], slack[T, b], attached[S])
                if v > best[S] or pred[S] < 0:
                    best[S], pred[S] = v, b
    order, margins, S = [], [], n_s - 1
    while S:
        b = int(pred[S])
        T = S ^ (1 << b)
        order.append(b)
        margins.append(float(min(slack[T, b], attached[S])))
        S = T
    return order[::-1], margins[::-1], float(best[n_s - 1])


def exact_evaluations(p: int) -> int:
    """Capacity margins the exact DP evaluates for ``p`` moving cables: ``p 2^(p-1)`` slack
    states and ``2^p - 2`` re-tensioned ones.
    """
    return p * (1 << max(p - 1, 0)) + max((1 << p) - 2, 0)


def _margin_cost(problem, W_old, W_new, moving, vertices) -> float:
    """Wall time of one capacity margin [s] on this reconfiguration's slack states: one
    warm-up call (compilation), then ``p`` states of the empty set timed batched.
    """
    import time

    p = len(moving)
    _slack_margins(problem, W_old, W_new, moving, [0], 0, vertices)
    t0 = time.perf_counter()
    for b in range(p):
        _slack_margins(problem, W_old, W_new, moving, [0], b, vertices)
    return (time.perf_counter() - t0) / p


def beam_order(problem, W_old, W_new, moving, vertices, width: int, progress=None):
    """Max-min order by a beam search over the subset lattice, layer by layer.

    Layer ``j`` keeps the ``width`` subsets of ``j`` moved cables with the largest ``best(S)``
    (ties: the smaller bitmask), each with its argmax predecessor among the kept subsets of
    layer ``j - 1``; the margins of the states reached are evaluated batched per layer. It is
    the DP of :func:`best_order` restricted to the kept subsets, hence exact whenever ``width
    >= C(p, j)`` for every layer, and in general a lower bound of the best smallest margin
    whose order is feasible exactly when its margins (reported, evaluated, not estimated) are
    positive. At most ``width p (p + 1)`` margins, ``O(width p)`` memory.

    ``progress`` (a :class:`rcdpr.progress.Tracker`, optional) advances by one per layer.

    Returns ``(order, margins, best)`` as :func:`best_order`.
    """
    p = len(moving)
    beam = {0: (np.inf, -1, None, np.inf)}
    layers = [beam]
    for j in range(p):
        cand = sorted({(S, b) for S in beam for b in range(p) if not S >> b & 1},
                      key=lambda sb: (sb[0] | 1 << sb[1], sb[1]))
        targets = sorted({S | 1 << b for S, b in cand})
        att = dict(zip(targets, _attached_margins(problem, W_old, W_new, moving, targets,
                                                  vertices)))
        slack = {}
        for b in range(p):
            Ss = [S for S, bb in cand if bb == b]
            slack.update(zip(((S, b) for S in Ss),
                             _slack_margins(problem, W_old, W_new, moving, Ss, b, vertices)))
        nxt: dict = {}                        # bitmask -> (best, b, predecessor, g)
        for S, b in cand:                     # per target, ties keep the lowest b
            T = S | 1 << b
            g = min(slack[S, b], att[T])
            v = min(beam[S][0], g)
            if T not in nxt or v > nxt[T][0]:
                nxt[T] = (v, b, S, g)
        beam = {T: nxt[T] for T in sorted(nxt, key=lambda T: (-nxt[T][0], T))[:width]}
        layers.append(beam)
        if progress is not None:
            progress.advance()
    order, margins, S = [], [], (1 << p) - 1
    for j in range(p, 0, -1):
        v, b, T, g = layers[j][S]
        order.append(b)
        margins.append(float(g))
        S = T
    return order[::-1], margins[::-1], float(layers[p][(1 << p) - 1][0])


# ------------------------------------------------------------------------------ public API
def sequence_reconfiguration(problem, pose: ArrayLike, exit_old: ArrayLike, exit_new: ArrayLike,
                             wrench_set: Optional[ArrayLike] = None, *,
                             rotation: Optional[ArrayLike] = None,
                             atol: float = 1e-9, max_evaluations: int = DEFAULT_MAX_EVALUATIONS,
                             max_seconds: Optional[float] = None,
                             progress=None) -> ReconfigurationSequence:
    """Statically safe order of the exit-point moves of one reconfiguration.

    Parameters
    ----------
    problem : rcdpr.model.Problem
        Robot (anchors, tension bounds of eq. 5, radius of gyration of eq. 20) and task
        (required wrench set, weight).
    pose : array_like, shape (3,)
        Hand-over platform position [m] (the platform is at rest there).
    exit_old, exit_new : array_like, shape (m, 3)
        Exit points before / after the reconfiguration [m].
    wrench_set : array_like, shape (n_v, 6), optional
        Vertices of the wrench set to hold first [N, N m] (weight included); default the
        task's required wrench set.
    rotation : array_like, shape (3, 3), optional
        Platform orientation; default the task's constant orientation.
    atol : float
        Exit points equal after rounding to multiples of ``atol`` [m] do not move
        (:func:`rcdpr.planning.costs.moved_cables`, the rule of ``mu1``).
    max_evaluations : int
        Capacity margins allowed per wrench level: the exact DP when it needs no more
        (:func:`exact_evaluations`), else :func:`beam_order` with the widest beam that fits;
        time and memory are bounded by it for any number of moving cables.
    max_seconds : float, optional
        Time allowed per wrench level [s] (default ``DEFAULT_MAX_SECONDS`` at the time of the
        call): the evaluations are also bounded by it over the cost
        of one margin, timed on ``p`` of this reconfiguration's slack states (after one
        warm-up call: compilation is not counted).
    progress : rcdpr.progress.ProgressCallback, optional
        Stage ``"reconfiguration order search"``: the moving cables placed, per wrench level
        tried (``p`` per level; a beam search advances layer by layer).

    Returns
    -------
    ReconfigurationSequence

    Raises
    ------
    ProblemError
        Wrong shapes, non-finite values, a zero-length cable, too many moving cables.
    """
    W_old, W_new, l_old, l_new = state_matrices(problem, pose, exit_old, exit_new, rotation)
    moving = [int(c) for c in np.flatnonzero(moved_cables(exit_old, exit_new, atol))]
    verts = _vertices(wrench_set, problem)
    if not moving:
        return ReconfigurationSequence((), (), float("inf"), "task", False, l_old, l_new)
    p = len(moving)
    if p > MAX_MOVING:
        raise ProblemError("exit_new", f"{p} exit points move; at most {MAX_MOVING}")
    budget = int(max_evaluations)
    if budget < 1:
        raise ProblemError("max_evaluations", f"must be a positive count, got {max_evaluations!r}")
    max_seconds = DEFAULT_MAX_SECONDS if max_seconds is None else max_seconds
    if not max_seconds > 0:
        raise ProblemError("max_seconds", f"must be a positive time [s], got {max_seconds!r}")
    if exact_evaluations(p) > 64:                 # small searches are not worth timing
        per = _margin_cost(problem, W_old, W_new, moving, verts)
        budget = min(budget, int(max_seconds / per)) if per > 0 else budget
    width = max(1, budget // (p * (p + 1)))
    search = "exact" if exact_evaluations(p) <= budget else f"beam:{width}"
    weight = np.asarray(problem.task.weight_wrench(), float)[None, :]
    task = None
    with Tracker(progress, "reconfiguration order search", p, "cables placed") as tr:
        for i, (level, v) in enumerate((("task", verts), ("weight", weight))):
            tr.update(tr.done, p * (i + 1))
            if search == "exact":
                order, margins, best = best_order(*_margins(problem, W_old, W_new, moving, v))
                tr.advance(p)
            else:
                order, margins, best = beam_order(problem, W_old, W_new, moving, v, width, tr)
            task = best if task is None else task
            if best > 0.0:
                break
        else:
            level = "none"
    return ReconfigurationSequence(order=tuple(moving[b] for b in order), margins=tuple(margins),
                                   min_margin=best, wrench=level, supported=level == "none",
                                   lengths_old=l_old, lengths_new=l_new, task_min_margin=task,
                                   search=search)


def handovers(problem, plan, path=None):
    """Hand-over points of a plan: ``(step, point, config_old, config_new)`` per reconfiguration.

    The reconfiguration into step ``n`` happens at its first point ``q = steps[n].first``
    (both configurations are feasible there, Corollary 2; ``docs/planning.md``, Step IX
    convention): the platform arrives at ``q`` with ``C_old`` and leaves with ``C_new``.

    Returns
    -------
    list of (int, int, int, int), path object (``positions`` (n_P, 3), ``rotations``)
    """
    steps = steps_of(plan)
    config, path = point_configs(problem, plan, path)
    out = []
    for n in range(1, len(steps)):
        q = steps[n].first
        out.append((n, q, int(config[q - 1]), int(config[q])))
    return out, path


def sequence_plan(problem, plan, path=None, wrench_set: Optional[ArrayLike] = None, *,
                  progress=None) -> list:
    """One :class:`ReconfigurationSequence` per reconfiguration of a plan, in step order.

    Parameters
    ----------
    problem : rcdpr.model.Problem
        The problem the plan was made for.
    plan : rcdpr.planning.Plan or dict
        ``steps`` with ``first``, ``last``, ``config`` (a plan or its JSON dictionary).
    path : path object, optional
        The discretized path of the plan (``positions``, ``rotations``); default the
        problem's own (:func:`rcdpr.mapping.key.resolve_path`).
    wrench_set : array_like, shape (n_v, 6), optional
        As :func:`sequence_reconfiguration`.
    progress : rcdpr.progress.ProgressCallback, optional
        Reconfigurations sequenced (stage ``"reconfiguration sequencing"``).

    Returns
    -------
    list of ReconfigurationSequence
        Entry ``n - 1`` belongs to the reconfiguration into step ``n`` at its first point.
    """
    hand, path = handovers(problem, plan, path)
    cs = problem.configurations()
    out = []
    with Tracker(progress, "reconfiguration sequencing", len(hand), "reconfigurations") as t:
        for _, q, c_old, c_new in hand:
            ep = np.asarray(cs.exit_points(np.array([c_old, c_new])), float)
            out.append(sequence_reconfiguration(problem, path.positions[q], ep[0], ep[1],
                                                wrench_set, rotation=path.rotations[q]))
            t.advance()
    return out
