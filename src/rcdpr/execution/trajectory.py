"""Cable set-points along an executed plan: cable lengths and tensions per path point.

The executor streams, for every path point ``P_i`` of a plan, the platform pose and what the
winch drivers need: the length of every cable (inverse kinematics, paper §2.1) and the
minimum-norm tension distribution balancing the nominal external wrench (the weight; §2.2,
eqs. 3 and 5). Both come from the same kernels the feasibility map uses
(:func:`rcdpr.constraints.statics.cable_geometry`, :func:`rcdpr.constraints.wrench.min_norm_tensions`), so the numbers
the cell receives are the ones the planner reasoned about.

ROS-free: the executor node converts its messages to the arrays below.
"""

from __future__ import annotations

from typing import NamedTuple, Optional

import numpy as np
from numpy.typing import ArrayLike

from rcdpr.constraints import statics, wrench
from rcdpr.errors import ProblemError
from rcdpr.planning.steps import step_table, steps_of


class CableStates(NamedTuple):
    """Cable set-points of ``n`` poses of an ``m``-cable robot.

    Attributes
    ----------
    lengths : ndarray, shape (n, m)
        Cable lengths ``||A_i - B_i||`` [m] (straight massless cables, §2.1).
    tensions : ndarray, shape (n, m)
        Minimum 2-norm tensions [N] with ``W tau + w_g = 0`` (eq. 3) and
        ``tau_min <= tau <= tau_max`` (eq. 5); NaN rows where no distribution exists.
    exists : ndarray of bool, shape (n,)
        Whether a tension distribution exists at the pose (wrench feasibility for the weight).
    """

    lengths: np.ndarray
    tensions: np.ndarray
    exists: np.ndarray


class Trajectory(NamedTuple):
    """A plan laid out per path point (see :func:`plan_trajectory`).

    Attributes
    ----------
    positions : ndarray, shape (n, 3)
        Platform positions [m], base frame.
    rotations : ndarray, shape (n, 3, 3)
        Platform orientations.
    configuration : ndarray of int, shape (n,)
        Configuration index used at each point.
    step : ndarray of int, shape (n,)
        Plan step (0-based) of each point.
    exit_points : ndarray, shape (n, m, 3)
        Exit points in use at each point [m].
    states : CableStates
        Lengths and tensions at each point.
    """

    positions: np.ndarray
    rotations: np.ndarray
    configuration: np.ndarray
    step: np.ndarray
    exit_points: np.ndarray
    states: CableStates


def cable_states(problem, exit_points: ArrayLike, positions: ArrayLike,
                 rotations: Optional[ArrayLike] = None) -> CableStates:
    """Cable lengths and minimum-norm tensions at a batch of poses.

    Parameters
    ----------
    problem : rcdpr.model.Problem
        Supplies the platform anchors ``b_i^p``, the tension bounds and the weight wrench.
    exit_points : array_like, shape (n, m, 3)
        Exit points ``a_i^b`` in use at each pose [m].
    positions : array_like, shape (n, 3)
        Platform positions [m].
    rotations : array_like, shape (n, 3, 3), optional
        Platform orientations; default the task's constant orientation.

    Returns
    -------
    CableStates
        ``lengths`` and ``tensions`` of shape (n, m), ``exists`` of shape (n,).

    Raises
    ------
    ProblemError
        Shapes that do not match ``m`` or each other, non-finite values, an empty batch.
    """
    robot = problem.robot
    t = np.asarray(positions, dtype=float)
    if t.ndim != 2 or t.shape[1] != 3:
        raise ProblemError("positions", f"expected shape (n, 3), got {t.shape}")
    n = t.shape[0]
    if n == 0:
        raise ProblemError("positions", "is empty; give at least one pose")
    a = np.asarray(exit_points, dtype=float)
    if a.shape != (n, robot.n_cables, 3):
        raise ProblemError("exit_points", f"expected shape ({n}, {robot.n_cables}, 3) "
                           f"(n poses, m cables), got {a.shape}")
    if rotations is None:
        rot = np.broadcast_to(problem.task.rotation, (n, 3, 3))
    else:
        rot = np.asarray(rotations, dtype=float)
        if rot.shape != (n, 3, 3):
            raise ProblemError("rotations", f"expected shape ({n}, 3, 3), got {rot.shape}")
    geom = statics.cable_geometry(a, t, rot, robot.anchors)          # raises on non-finite
    W = statics.wrench_matrix(geom.unit, geom.r)                      # (n, 6, m), eq. 3
    tau, ok = wrench.min_norm_tensions(W, problem.task.weight_wrench(),
                                       robot.tension_min, robot.tension_max)
    return CableStates(lengths=geom.length, tensions=tau, exists=ok)


def plan_trajectory(problem, plan, path=None) -> Trajectory:
    """Lay a plan out per path point: poses, configuration, exit points, lengths, tensions.

    Parameters
    ----------
    problem : rcdpr.model.Problem
        The problem the plan was made for (configuration set, robot, task path).
    plan : rcdpr.planning.Plan or dict
        A plan object or its dictionary (:func:`rcdpr.io.plan_io.plan_dict` /
        :func:`rcdpr.io.plan_io.read_plan`): ``steps`` with ``first``, ``last``, ``config``.
    path : rcdpr.path.Path, optional
        The discretized path the plan was made on; default ``problem.discretized_path()``.

    Returns
    -------
    Trajectory

    Raises
    ------
    ProblemError
        Steps that do not cover the path in order, configuration indices out of range, a
        problem without a path when ``path`` is not given.
    """
    steps = steps_of(plan)
    if path is None:
        if problem.path is None:
            raise ProblemError("path", "the problem has no task path; pass `path`")
        path = problem.discretized_path()
    n = len(path.positions)
    step, config = step_table(steps, n)
    cs = problem.configurations()
    if config.max() >= cs.n_configs:
        raise ProblemError("plan.steps", f"configuration {int(config.max())} out of range "
                           f"(the set has {cs.n_configs})")
    uniq, inv = np.unique(config, return_inverse=True)
    ep = np.asarray(cs.exit_points(uniq), dtype=float)[inv.reshape(-1)]    # (n, m, 3)
    states = cable_states(problem, ep, path.positions, path.rotations)
    return Trajectory(positions=np.asarray(path.positions, float),
                      rotations=np.asarray(path.rotations, float), configuration=config,
                      step=step, exit_points=ep, states=states)
