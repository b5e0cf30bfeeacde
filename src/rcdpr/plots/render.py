"""Matplotlib rendering of a problem: base box, exit-point grid, environment, path, cables.

Used by ``rcdpr render`` and for the documentation images, so that a reader can judge a problem
description (e.g. the reconstructed tube structure of the bundled cases, paper §4, Fig. 10) at
a glance. Figures are written with the Agg backend, atomically (temporary file + ``os.replace``).
"""

from __future__ import annotations

import os
import pathlib
from typing import Any, Optional

import numpy as np

from rcdpr.atomic import atomic_savefig
from rcdpr.errors import ProblemError
from rcdpr.plots.draw import (cable_legend_handles, coords, draw_cables, draw_obstacles,
                              draw_platform, draw_via_points, gids, layout_overlaps,
                              obstacle_legend_handles, platform_outline, style_axes)
from rcdpr.plots.scene import cable_states, scene_obstacles

__all__ = ["render_problem", "draw_problem", "path_positions_of", "platform_position_of"]

_BOX_EDGES = [(0, 1), (1, 3), (3, 2), (2, 0), (4, 5), (5, 7), (7, 6), (6, 4),
              (0, 4), (1, 5), (2, 6), (3, 7)]
GRID_COLOR = "#74a9cf"   # possible exit points
PATH_COLOR = "#1f4e9c"   # the task path


def _box_corners(lo, hi) -> np.ndarray:
    """Corners of an axis-aligned box, shape (8, 3), index bits (x, y, z)."""
    return np.array([[(hi if i & 4 else lo)[0], (hi if i & 2 else lo)[1], (hi if i & 1 else lo)[2]]
                     for i in range(8)])


def _base_bounds(problem) -> tuple[np.ndarray, np.ndarray]:
    b = problem.layout.base_bounds
    if b is not None:
        return b
    pts = problem.configurations().exit_points().reshape(-1, 3)
    return pts.min(axis=0), pts.max(axis=0)


def path_positions_of(problem) -> Optional[np.ndarray]:
    """Positions (n_P, 3) [m] of ``problem.discretized_path()``; None if the problem has no path.

    A path that cannot be discretized raises (:class:`rcdpr.errors.PathError`).
    """
    if problem.path is None:
        return None
    return np.asarray(problem.discretized_path().positions, dtype=float)


def platform_position_of(problem, path_positions: Optional[np.ndarray] = None) -> np.ndarray:
    """Default platform position for drawing cables: first path point, else the base centre."""
    if path_positions is not None and len(path_positions):
        return np.asarray(path_positions[0], dtype=float)
    lo, hi = _base_bounds(problem)
    return (lo + hi) / 2.0


def _grid_points(problem) -> np.ndarray:
    points, _ = problem.configurations().distinct_exit_points()
    return np.unique(np.concatenate(points), axis=0)


def draw_problem(ax, problem, *, view: str = "3d", config: Optional[int] = None,
                 path_positions: Optional[np.ndarray] = None,
                 platform_position: Optional[np.ndarray] = None,
                 via_points: Optional[dict] = None, obstacles=None, states=None) -> dict:
    """Draw a problem into one matplotlib axes.

    Parameters
    ----------
    ax : matplotlib Axes (``view="top"``) or Axes3D (``view="3d"``)
    problem : rcdpr.model.Problem
    view : {"3d", "top"}
        3-D view, or top view (x_b up, y_b to the left: seen from above).
    config : int, optional
        Configuration index whose exit points and cables are drawn; each cable is coloured by
        the constraint it violates at the platform position (:func:`rcdpr.plots.scene.cable_states`).
    path_positions : ndarray, shape (n_P, 3), optional
        Path to draw [m].
    platform_position : ndarray, shape (3,), optional
        Platform CoM for the cables (default :func:`platform_position_of`).
    via_points : dict name -> (3,), optional
        Via points, drawn with their names.
    obstacles : list of :class:`rcdpr.plots.scene.Obstacle`, optional
        Default ``scene_obstacles(problem.environment)`` (pass it to build it once per figure).
    states : :class:`rcdpr.plots.scene.CableStates`, optional
        The cables of ``config`` if already evaluated (default: evaluated here).

    Returns
    -------
    dict
        What was drawn: ``grid_points``, ``objects``, ``objects_by_kind`` ({kind: n}),
        ``cables``, ``path_points``, ``via_points``, ``cable_states`` (or None) and
        ``platform_edges`` (edges of the platform outline, drawn at ``platform_position``:
        the convex hull of the anchor points, :func:`rcdpr.plots.draw.platform_outline`).
    """
    if view not in ("3d", "top"):
        raise ProblemError("view", f"expected '3d' or 'top', got {view!r}")
    top = view == "top"
    if obstacles is None:
        obstacles = scene_obstacles(problem.environment)

    def line(points, **kw):
        return ax.plot(*coords(points, view), **kw)

    counts = {"grid_points": 0, "objects": len(obstacles), "cables": 0, "path_points": 0,
              "via_points": 0, "cable_states": None, "objects_by_kind": {}}
    for ob in obstacles:
        counts["objects_by_kind"][ob.kind] = counts["objects_by_kind"].get(ob.kind, 0) + 1
    lo, hi = _base_bounds(problem)
    corners = _box_corners(lo, hi)
    for i, j in _BOX_EDGES:
        line(corners[[i, j]], color="0.45", lw=0.8)

    grid = _grid_points(problem)
    counts["grid_points"] = len(grid)
    ax.scatter(*coords(grid, view), s=6, color=GRID_COLOR, label="possible exit points",
               **({} if top else {"depthshade": False}))
    draw_obstacles(ax, obstacles, view)

    if path_positions is not None and len(path_positions):
        path_positions = np.asarray(path_positions, dtype=float)
        line(path_positions, color=PATH_COLOR, lw=1.2, label="path", zorder=4)
        ax.scatter(*coords(path_positions[:1], view), s=30, color=PATH_COLOR, marker="o",
                   zorder=4)
        counts["path_points"] = len(path_positions)
    if via_points:
        draw_via_points(ax, via_points, view)
        counts["via_points"] = len(via_points)

    t = platform_position if platform_position is not None \
        else platform_position_of(problem, path_positions)
    counts["platform_edges"] = len(draw_platform(
        ax, platform_outline(problem.robot.anchors, t, problem.task.rotation), view))
    if config is not None:
        if states is None:
            states = cable_states(problem, int(config), t)
        draw_cables(ax, states, view)
        ax.scatter(*coords(states.exit_points, view), s=30, color="tab:green", zorder=7,
                   **({} if top else {"depthshade": False}))
        counts["cables"] = len(states.exit_points)
        counts["cable_states"] = states

    style_axes(ax, view, lo, hi)
    return counts


def render_problem(problem, out_file: str | os.PathLike, *, config: Optional[int] = None,
                   path_positions: Any = "auto", platform_position: Optional[np.ndarray] = None,
                   title: Optional[str] = None, dpi: int = 120) -> dict:
    """Write a PNG with a 3-D view and a top view of ``problem``.

    Parameters
    ----------
    problem : rcdpr.model.Problem
    out_file : path-like
        PNG file to write (atomically; the directory must exist).
    config : int, optional
        Configuration index whose exit points and cables are drawn.
    path_positions : ndarray (n_P, 3), None or "auto"
        Path to draw; ``"auto"`` builds it from ``problem.path`` when possible.
    platform_position : ndarray (3,), optional
        Platform CoM used for the cables.
    title : str, optional
    dpi : int

    Returns
    -------
    dict
        The counts of :func:`draw_problem` (of the 3-D view) plus ``file`` (the written path)
        , ``gids`` (every artist id of the figure, :func:`rcdpr.plots.draw.gids`) and
        ``overlaps`` (:func:`rcdpr.plots.draw.layout_overlaps`, empty when no legend covers an
        axes).
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if config is not None:
        problem.configurations()._indices(config, "config")  # clear error before drawing
    via_points = None
    if isinstance(path_positions, str) and path_positions == "auto":
        path_positions = path_positions_of(problem)
        if path_positions is not None:
            via_points = problem.discretized_path().via_points
    obstacles = scene_obstacles(problem.environment)
    out_file = pathlib.Path(out_file)
    fig = plt.figure(figsize=(15, 7.4))
    try:
        gs = fig.add_gridspec(1, 2, width_ratios=[1.25, 1.0])
        ax3 = fig.add_subplot(gs[0], projection="3d")
        ax2 = fig.add_subplot(gs[1])
        kw = dict(config=config, path_positions=path_positions, platform_position=platform_position,
                  via_points=via_points, obstacles=obstacles)
        counts = draw_problem(ax3, problem, view="3d", **kw)
        draw_problem(ax2, problem, view="top", states=counts["cable_states"], **kw)
        handles = [h for h in ax2.get_legend_handles_labels()[0]] \
            + obstacle_legend_handles(obstacles) + cable_legend_handles(counts["cable_states"],
                                                                        config)
        fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 5), fontsize=8,
                   frameon=False)
        ax3.set_title("3-D view", fontsize=10)
        ax2.set_title("top view (looking down -z_b)", fontsize=10)
        if title is None:
            cs = problem.configurations()
            title = f"{problem.name}: {cs.n_configs} configurations " \
                    f"({' x '.join(str(n) for n in cs.shape)}), {len(obstacles)} obstacles"
            if config is not None:
                par = ", ".join(f"{k} = {v:g}" for k, v in cs.parameters(int(config)).items())
                title += f"; configuration {config} ({par})"
        fig.suptitle(title, fontsize=11)
        fig.tight_layout(rect=(0, 0.06, 1, 0.96))
        atomic_savefig(fig, out_file, dpi=dpi)
        counts["gids"] = gids(fig)
        counts["overlaps"] = layout_overlaps(fig)
    finally:
        plt.close(fig)
    counts["file"] = out_file
    return counts
