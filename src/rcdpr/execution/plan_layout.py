"""What the executor checks and computes before anything moves: plan identity, layout, set-points.

* :func:`robot_id`: the identity of a robot (content hash of the robot, its motor and the
  layout); a plan carries it, the executor refuses a plan whose id is not its robot's.
* :func:`layout_plan`: a plan (as arrays, parsed from the ROS message by the node) validated
  and laid out per path point.
* :func:`task_setpoints`: the time-parameterized motion (:mod:`rcdpr.execution.motion`) sampled
  at the controller rate, with the min-norm tensions (:func:`rcdpr.trajectory.cable_states`)
  and the path index of every sample, for every step; refused if any value is not finite.
* :func:`change_steps`: the exit-point changes of a reconfiguration, one cable at a time in the
  order of the statically safe sequence (:mod:`rcdpr.execution.sequencing`), with the
  exit points in use after each change.

ROS-free.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from rcdpr.errors import ProblemError
from rcdpr.mapping.key import content_hash
from rcdpr.execution import motion as M


#: Exit-point displacement [m] below which a cable counts as not moved (the sequencing decides
#: which cables move with rcdpr.costs.moved_cables; this only guards against a disagreement).
MOVE_TOL = 1e-6


class WrongRobotError(ProblemError):
    """The plan was made for another robot (its ``robot_id`` is not the executor's)."""


class NonFiniteSetpointError(ProblemError):
    """A set-point of the plan (pose, exit point, length, velocity, tension) is not finite."""


def robot_id(problem) -> str:
    """Content hash (SHA-256, 64 hex digits) identifying a robot: what a plan must match.

    Covers the robot's canonical description (anchors, cable, stiffness, tension bounds; as in
    :meth:`rcdpr.model.Problem.canonical`), its motor data (the motion limits derive from it)
    and the layout (value sets, constants, exit-point expressions: the configuration set the
    plan's indices refer to). Not the task, environment or path: a plan is for a robot and a
    map (``map_id`` identifies the latter). The one definition; the planner stamps it into the
    plan, the executor compares.
    """
    can = problem.canonical()
    motor = problem.robot.motor
    material = {"format": 1, "robot": can["robot"], "layout": can["layout"],
                "motor": None if motor is None else motor.model_dump(mode="json")}
    return content_hash(material)


def check_robot(plan_robot_id: str, problem) -> None:
    """Raise :class:`WrongRobotError` (field ``plan.robot_id``) unless the ids match."""
    own = robot_id(problem)
    if not plan_robot_id:
        raise WrongRobotError("plan.robot_id", f"is empty: the plan does not say which robot "
                              f"it was made for; this executor runs robot {own[:12]}...")
    if plan_robot_id != own:
        raise WrongRobotError("plan.robot_id", f"{plan_robot_id[:12]}... is another robot; this "
                              f"executor runs {problem.name} ({own[:12]}...): nothing moved")


@dataclass(frozen=True)
class PlanLayout:
    """A validated plan per path point (shapes: n path points, K steps, m cables).

    ``positions (n, 3)`` [m], ``quaternions (n, 4)`` (x, y, z, w), ``rotations (n, 3, 3)``,
    ``step (n,)``, ``exit_points (n, m, 3)`` [m], ``step_exit_points (K, m, 3)`` [m],
    ``first``, ``last (K,)`` path indices of each step.
    """

    positions: np.ndarray
    quaternions: np.ndarray
    rotations: np.ndarray
    step: np.ndarray
    exit_points: np.ndarray
    step_exit_points: np.ndarray
    first: np.ndarray
    last: np.ndarray

    @property
    def n_steps(self) -> int:
        return int(self.first.shape[0])


def layout_plan(positions, quaternions, steps: Sequence, n_point_configuration: int,
                m: int) -> PlanLayout:
    """Validate a plan and lay it out per path point.

    Parameters
    ----------
    positions : array_like, shape (n, 3)
        Path poses' positions [m].
    quaternions : array_like, shape (n, 4)
        Their orientations (x, y, z, w); the zero quaternion means identity.
    steps : sequence of (first, last, cables, exit_points)
        Per step: first and last path index, the 0-based cable indices of its configuration's
        exit points and those exit points (k, 3) [m] in the same order.
    n_point_configuration : int
        Length of the plan's per-point configuration list (0 or n).
    m : int
        Number of cables of the robot.

    Raises
    ------
    ProblemError
        Empty plan, steps not covering the path in order, wrong cables, mismatched lengths
        (fields ``plan.path_poses``, ``plan.steps[k]``, ``plan.steps[k].configuration.
        exit_points``, ``plan.point_configuration``).
    NonFiniteSetpointError
        Non-finite poses or exit points (fields ``plan.path_poses``, ``plan.steps``).
    """
    from rcdpr.rotations import quaternion_to_matrix

    pos = np.asarray(positions, dtype=float).reshape(-1, 3)
    quat = np.asarray(quaternions, dtype=float).reshape(-1, 4)
    n = pos.shape[0]
    if n == 0:
        raise ProblemError("plan.path_poses", "is empty")
    if not steps:
        raise ProblemError("plan.steps", "is empty")
    if n_point_configuration not in (0, n):
        raise ProblemError("plan.point_configuration",
                           f"has {n_point_configuration} entries, path_poses {n}")
    if not (np.isfinite(pos).all() and np.isfinite(quat).all()):
        raise NonFiniteSetpointError("plan.path_poses", "contains non-finite values")
    step = np.full(n, -1, dtype=np.intp)
    sep = np.zeros((len(steps), m, 3))
    firsts, lasts = np.zeros(len(steps), np.intp), np.zeros(len(steps), np.intp)
    expected = 0
    for k, (f, la, cables, eps) in enumerate(steps):
        f, la = int(f), int(la)
        if f != expected or la < f or la >= n:
            raise ProblemError(f"plan.steps[{k}]", f"covers points {f}..{la}; steps must cover "
                               f"0..{n - 1} in order without gaps (expected first = {expected})")
        cab = [int(c) for c in cables]
        if sorted(cab) != list(range(m)):
            raise ProblemError(f"plan.steps[{k}].configuration.exit_points",
                               f"cables {sorted(cab)}; the robot has cables 0..{m - 1} "
                               "(0-based)")
        sep[k, np.array(cab)] = np.asarray(eps, dtype=float).reshape(m, 3)
        step[f:la + 1] = k
        firsts[k], lasts[k] = f, la
        expected = la + 1
    if expected != n:
        raise ProblemError("plan.steps", f"cover points 0..{expected - 1} of {n}")
    if not np.isfinite(sep).all():
        raise NonFiniteSetpointError("plan.steps", "exit points contain non-finite values")
    rot = np.stack([quaternion_to_matrix(q, f"plan.path_poses[{i}].orientation")
                    for i, q in enumerate(quat)])
    return PlanLayout(positions=pos, quaternions=quat, rotations=rot, step=step,
                      exit_points=sep[step], step_exit_points=sep, first=firsts, last=lasts)


@dataclass(frozen=True)
class StepSetpoints:
    """Set-points of one step at the controller rate: the samples and tensions [N] (n, m)."""

    samples: M.MotionSamples
    tensions: np.ndarray


def task_setpoints(problem, layout: PlanLayout, limits: M.MotionLimits, dt: float,
                   joint_kind: str = "length") -> tuple[M.PlanMotion, list[StepSetpoints]]:
    """Parameterize the plan and sample every step every ``dt`` seconds (plus its end).

    Raises
    ------
    NonFiniteSetpointError
        A sample without a tension distribution balancing the weight (NaN tensions: the pose is
        not wrench feasible with the step's configuration) or any other non-finite value;
        field ``plan.steps[k]``, with the time and path index.
    ProblemError
        From :func:`rcdpr.execution.motion.parameterize` or an unknown ``joint_kind``.
    """
    from rcdpr.execution.trajectory import cable_states

    motion = M.parameterize(problem.robot.anchors, layout.positions, layout.rotations,
                            layout.step, layout.exit_points, limits)
    out = []
    for k in range(motion.n_steps):
        s = M.sample_step(motion, k, dt)
        st = cable_states(problem, s.exit_points, s.position, s.rotation)
        idx = s.path_index
        values = (s.position, s.velocity, *s.joints(joint_kind), st.tensions)
        bad = ~np.all([np.isfinite(v).reshape(len(s), -1).all(axis=1) for v in values], axis=0)
        if bad.any():
            j = int(np.flatnonzero(bad)[0])
            raise NonFiniteSetpointError(
                f"plan.steps[{k}]", f"{int(bad.sum())} of {len(s)} set-points are not finite "
                f"(first at t = {s.time[j] - s.time[0]:.3f} s into the step, near path point "
                f"{int(idx[j])}): no tension distribution balances the weight there with the "
                f"step's configuration; nothing moved")
        out.append(StepSetpoints(samples=s, tensions=st.tensions))
    return motion, out


def bag_custom_data(problem, task_id: str, plan_robot_id: str, map_id: str, objective: str,
                    frame_id: str, limits: M.MotionLimits, joint_kind: str,
                    sequences: Sequence) -> dict:
    """The bag ``custom_data`` of a task (keys in docs/executor.md; all values strings).

    ``sequences``: the ReconfigurationSequence of every step (None for step 0), recorded as
    ``rcdpr.sequences`` = JSON list of ``{"step": k, **sequence.to_dict()}``.
    """
    seqs = [{"step": k, **q.to_dict()} for k, q in enumerate(sequences) if q is not None]
    return {"rcdpr.task_id": task_id, "rcdpr.robot": problem.name,
            "rcdpr.robot_id": plan_robot_id, "rcdpr.map_id": map_id,
            "rcdpr.objective": objective, "rcdpr.frame_id": frame_id,
            "rcdpr.sequences": json.dumps(seqs, allow_nan=False),
            **limits.custom_data(joint_kind)}


def change_steps(problem, layout: PlanLayout, k: int):
    """The exit-point changes entering step ``k``, one cable at a time, in sequence order.

    Returns ``(sequence, changes)``: the :class:`rcdpr.execution.sequencing.
    ReconfigurationSequence` at the hand-over pose (None for step 0) and a list of
    ``(cable, from (3,), to (3,), exit_points_after (m, 3))`` (0-based cable) in the order the
    sequence moves them.
    """
    if k == 0:
        return None, []
    from rcdpr.execution.sequencing import sequence_reconfiguration

    old, new = layout.step_exit_points[k - 1], layout.step_exit_points[k]
    q = M.handover_index(layout.step, k)
    seq = sequence_reconfiguration(problem, layout.positions[q], old, new,
                                   rotation=layout.rotations[q])
    current = old.copy()
    changes = []
    for c in seq.order:
        current = current.copy()
        current[c] = new[c]
        changes.append((int(c), old[c].copy(), new[c].copy(), current))
    left = np.flatnonzero(np.abs(new - current).max(axis=1) > MOVE_TOL)
    if left.size:
        raise ProblemError(f"plan.steps[{k}]", f"the sequence moves cables {list(seq.order)} "
                           f"(0-based) but the exit points of cables {left.tolist()} change too")
    return seq, changes
