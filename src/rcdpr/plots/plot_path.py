"""PNG of a task path in the spirit of the paper's Figs. 14-15 (3-D view + top view).

Covered segments solid red, supplementary traversals dashed orange (slightly offset so that a
repeated segment stays visible), via points green with their names and route order (1-based,
as P_1...), the discretized points as small dots, and every obstacle of the environment
(:mod:`rcdpr.plots.draw`: capsules, cylinders, spheres, boxes, meshes, labelled).
"""

from __future__ import annotations

import numpy as np

from rcdpr.atomic import atomic_savefig
from rcdpr.path import Path
from rcdpr.plots.draw import (coords, draw_obstacles, draw_via_points, obstacle_legend_handles,
                              scene_bounds, style_axes)
from rcdpr.plots.scene import scene_obstacles

__all__ = ["plot_path"]


def _labels(path: Path) -> dict[str, str]:
    """Via-point name -> 'name: 1,5,11' (route order, 1-based like the paper's P_k)."""
    order: dict[str, list[int]] = {}
    for k, name in enumerate(path.route):
        order.setdefault(name, []).append(k + 1)
    return {n: f"{n}: " + ",".join(map(str, ks)) for n, ks in order.items()}


def plot_path(path: Path, out, environment=None, title: str = "") -> dict:
    """Write a PNG of ``path`` to ``out`` atomically.

    Parameters
    ----------
    path : Path
        Result of :func:`rcdpr.path.build_path`.
    out : path-like
        PNG file name.
    environment : rcdpr.model.Environment, optional
        Obstacles to draw (every type).
    title : str

    Returns
    -------
    dict
        ``gids``: the id of every drawn artist (:func:`rcdpr.plots.draw.gids`); ``overlaps``:
        :func:`rcdpr.plots.draw.layout_overlaps` (empty when no legend covers an axes).
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rcdpr.plots.draw import gids, layout_overlaps

    via = path.via_points
    labels = _labels(path)
    obstacles = scene_obstacles(environment) if environment is not None else []
    fig = plt.figure(figsize=(15, 7.4))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax2 = fig.add_subplot(1, 2, 2)
    legs = list(zip(path.route[:-1], path.route[1:]))
    try:
        for ax, view in ((ax3, "3d"), (ax2, "top")):
            draw_obstacles(ax, obstacles, view)
            drawn = set()
            for a, b in path.segments[:path.n_covered]:
                lab = "covered segment" if "c" not in drawn else None
                drawn.add("c")
                ax.plot(*coords(np.stack([via[a], via[b]]), view), color="tab:red", lw=2,
                        label=lab, zorder=4)
            for k, (a, b) in enumerate(legs):
                if not path.leg_supplementary[k]:
                    continue
                pa, pb = via[a], via[b]
                n = np.cross(pb - pa, [0, 0, 1.0])
                n = n / np.linalg.norm(n) if np.linalg.norm(n) > 1e-9 else np.array([1.0, 0, 0])
                lab = "supplementary" if "s" not in drawn else None
                drawn.add("s")
                ax.plot(*coords(np.stack([pa, pb]) + 0.06 * n, view), color="tab:orange", lw=2,
                        ls="--", label=lab, zorder=4)
            P = path.positions
            ax.scatter(*coords(P, view), s=1 if view == "3d" else 2, color="tab:blue",
                       label=f"{path.n_points} path points", zorder=5,
                       **({"depthshade": False} if view == "3d" else {}))
            draw_via_points(ax, {n: via[n] for n in labels}, view, texts=labels)
        for a, b in legs:                       # route direction at leg midpoints (top view)
            pa, pb = via[a][[1, 0]], via[b][[1, 0]]
            d = pb - pa
            if np.linalg.norm(d) > 1e-6:
                m = 0.5 * (pa + pb)
                ax2.annotate("", xy=m + 0.08 * d / np.linalg.norm(d), xytext=m,
                             arrowprops=dict(arrowstyle="->", color="tab:blue", lw=1.2))
        start, end = path.route[0], path.route[-1]
        ax2.scatter(*coords(via[start], "top"), s=140, facecolors="none", edgecolors="k",
                    zorder=6, label=f"start {start}"
                    + (f", end {end} (square)" if end != start else " (= end)"))
        if end != start:
            ax2.scatter(*coords(via[end], "top"), s=140, marker="s", facecolors="none",
                        edgecolors="k", zorder=6)
        lo, hi = scene_bounds(path.positions, obstacles)
        style_axes(ax3, "3d", lo, hi, azim=-58)
        style_axes(ax2, "top", lo, hi, pad=0.4)
        ax3.set_title("3-D view", fontsize=9)
        ax2.set_title("top view (labels: via point: visit numbers along the route)", fontsize=9)
        handles = ax2.get_legend_handles_labels()[0] + obstacle_legend_handles(obstacles)
        fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 6), fontsize=8,
                   frameon=False)
        kind = "cycle" if path.closed else "open path"
        opts = "?" if path.route_options is None else str(path.route_options)
        fig.suptitle(f"{title}  Eulerian {kind}: length {path.length:.2f} m "
                     f"(segments {path.covered_length:.2f} m + supplementary "
                     f"{path.length - path.covered_length:.2f} m), {len(path.route)} via-point "
                     f"visits, route {path.route_index} of "
                     f"{opts if path.route_options else '>1000'}", fontsize=10)
        fig.tight_layout(rect=(0, 0.06, 1, 0.96))
        atomic_savefig(fig, out, dpi=110)
        return {"gids": gids(fig), "overlaps": layout_overlaps(fig)}
    finally:
        plt.close(fig)
