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

__all__ = ["render_problem", "draw_problem", "path_positions_of", "platform_position_of"]

_BOX_EDGES = [(0, 1), (1, 3), (3, 2), (2, 0), (4, 5), (5, 7), (7, 6), (6, 4),
              (0, 4), (1, 5), (2, 6), (3, 7)]
_MAX_MESH_FACES = 4000  # drawing more triangles only slows matplotlib down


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
                 platform_position: Optional[np.ndarray] = None) -> dict:
    """Draw a problem into one matplotlib axes.

    Parameters
    ----------
    ax : matplotlib Axes (``view="top"``) or Axes3D (``view="3d"``)
    problem : rcdpr.model.Problem
    view : {"3d", "top"}
        3-D view, or top view with y_b horizontal and x_b vertical.
    config : int, optional
        Configuration index whose exit points and cables are highlighted.
    path_positions : ndarray, shape (n_P, 3), optional
        Path to draw [m].
    platform_position : ndarray, shape (3,), optional
        Platform CoM for the cables (default :func:`platform_position_of`).

    Returns
    -------
    dict
        Counts of what was drawn: ``grid_points``, ``objects``, ``cables``, ``path_points``.
    """
    if view not in ("3d", "top"):
        raise ProblemError("view", f"expected '3d' or 'top', got {view!r}")
    top = view == "top"

    def P(points):  # (n, 3) -> coordinates for this view
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        return (points[:, 1], points[:, 0]) if top else (points[:, 0], points[:, 1], points[:, 2])

    def line(points, **kw):
        ax.plot(*P(points), **kw)

    counts = {"grid_points": 0, "objects": 0, "cables": 0, "path_points": 0}
    lo, hi = _base_bounds(problem)
    corners = _box_corners(lo, hi)
    for i, j in _BOX_EDGES:
        line(corners[[i, j]], color="0.45", lw=0.8)

    grid = _grid_points(problem)
    counts["grid_points"] = len(grid)
    ax.scatter(*P(grid), s=6, color="tab:blue", alpha=0.5, label="possible exit points",
               **({} if top else {"depthshade": False}))

    env = problem.environment
    tube = dict(color="goldenrod", solid_capstyle="round")
    p0, p1, r = env.capsules()
    for a, b in zip(p0, p1):
        line(np.stack([a, b]), lw=3.0, **tube)
    c0, c1, cr = env.cylinders()
    for a, b in zip(c0, c1):
        line(np.stack([a, b]), lw=4.0, color="darkorange")
    sc, sr = env.spheres()
    if len(sc):
        ax.scatter(*P(sc), s=(40 * sr / sr.max()) ** 2, color="darkorange", alpha=0.6)
    bc, bR, bh = env.boxes()
    unit = _box_corners(-np.ones(3), np.ones(3))
    for c, R, h in zip(bc, bR, bh):
        pts = (unit * h) @ R.T + c
        for i, j in _BOX_EDGES:
            line(pts[[i, j]], color="sienna", lw=1.2)
    meshes = env.meshes()
    for mesh in meshes:
        faces = mesh.faces[:: max(1, len(mesh.faces) // _MAX_MESH_FACES)]
        tri = mesh.vertices[faces]
        if top:
            ax.scatter(mesh.vertices[:, 1], mesh.vertices[:, 0], s=2, color="sienna", alpha=0.5)
        else:
            from mpl_toolkits.mplot3d.art3d import Poly3DCollection
            ax.add_collection3d(Poly3DCollection(tri, facecolor="sandybrown", edgecolor="sienna",
                                                 linewidth=0.1, alpha=0.5))
    counts["objects"] = len(p0) + len(c0) + len(sc) + len(bc) + len(meshes)
    if len(p0):
        line(np.stack([p0[0], p0[0]]), lw=3.0, label="environment", **tube)

    if path_positions is not None and len(path_positions):
        path_positions = np.asarray(path_positions, dtype=float)
        line(path_positions, color="tab:red", lw=1.2, label="path")
        ax.scatter(*P(path_positions[:1]), s=30, color="tab:red", marker="o")
        counts["path_points"] = len(path_positions)

    if config is not None:
        cs = problem.configurations()
        a = cs.exit_points(int(config))
        t = platform_position if platform_position is not None \
            else platform_position_of(problem, path_positions)
        t = np.asarray(t, dtype=float)
        if t.shape != (3,) or not np.all(np.isfinite(t)):
            raise ProblemError("position", f"expected 3 finite numbers, got {t.tolist()}")
        b = t + np.asarray(problem.robot.anchors) @ problem.task.rotation.T
        for ai, bi in zip(a, b):
            line(np.stack([ai, bi]), color="black", lw=0.8)
        ax.scatter(*P(a), s=30, color="tab:green", label=f"exit points of configuration {config}",
                   **({} if top else {"depthshade": False}))
        ax.scatter(*P(b), s=6, color="black")
        counts["cables"] = len(a)

    if top:
        ax.set_aspect("equal")
        ax.set_xlabel("y_b [m]")
        ax.set_ylabel("x_b [m]")
        pad = 0.1
        ax.set_xlim(lo[1] - pad, hi[1] + pad)
        ax.set_ylim(lo[0] - pad, hi[0] + pad)
        ax.grid(True, lw=0.3)
    else:
        ax.set_xlabel("x_b [m]")
        ax.set_ylabel("y_b [m]")
        ax.set_zlabel("z_b [m]")
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], hi[2])
        ax.set_box_aspect(tuple(np.maximum(hi - lo, 1e-3)))
        ax.view_init(elev=22, azim=-60)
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
        The counts of :func:`draw_problem` plus ``file`` (the written path).
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if config is not None:
        problem.configurations()._indices(config, "config")  # clear error before drawing
    if isinstance(path_positions, str) and path_positions == "auto":
        path_positions = path_positions_of(problem)
    out_file = pathlib.Path(out_file)
    fig = plt.figure(figsize=(15, 6.8))
    try:
        gs = fig.add_gridspec(1, 2, width_ratios=[1.25, 1.0])
        ax3 = fig.add_subplot(gs[0], projection="3d")
        ax2 = fig.add_subplot(gs[1])
        kw = dict(config=config, path_positions=path_positions, platform_position=platform_position)
        counts = draw_problem(ax3, problem, view="3d", **kw)
        draw_problem(ax2, problem, view="top", **kw)
        ax2.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=4, fontsize=8)
        ax3.set_title("3-D view", fontsize=10)
        ax2.set_title("top view", fontsize=10)
        if title is None:
            cs = problem.configurations()
            title = f"{problem.name}: {cs.n_configs} configurations " \
                    f"({' x '.join(str(n) for n in cs.shape)}), {len(problem.environment.objects)} " \
                    f"obstacles" + (f", configuration {config}: {cs.parameters(int(config))}"
                                    if config is not None else "")
        fig.suptitle(title, fontsize=11)
        fig.tight_layout()
        atomic_savefig(fig, out_file, dpi=dpi)
    finally:
        plt.close(fig)
    counts["file"] = out_file
    return counts
