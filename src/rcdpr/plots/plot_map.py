"""Pictures of a feasibility map in the spirit of the paper's Figs. 6 and 17 (§3.6, §4.2.1).

The paper draws ``F[i, j]`` with the path points on the horizontal axis and one row per
configuration. With 14,400 configurations a full image is unreadable, so
:func:`plot_feasibility_map` shows

* the ``top`` configurations with the largest coverage (fraction of feasible path points),
  sorted by coverage, best on top, feasible poses dark;
* under it, on the same x axis, the number of feasible configurations at every path point
  (a point with zero needs no planner to be declared unreachable);
* on the right, the histogram of coverage over *all* configurations;
* with the problem, a top view of the cell: every obstacle (labelled, :mod:`rcdpr.plots.draw`),
  the path points coloured by their number of feasible configurations, those reachable by none
  marked in the colour of the constraint most configurations violate there (the cable colours of
  :mod:`rcdpr.plots.scene`), and the via points.
"""

from __future__ import annotations

import os

import numpy as np

from rcdpr.atomic import atomic_path

__all__ = ["plot_feasibility_map", "map_figure", "coverage_order"]


def coverage_order(feasible: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Configurations sorted by coverage, best first (ties by index).

    Parameters
    ----------
    feasible : bool (n_configs, n_points)

    Returns
    -------
    (order (n_configs,) int, coverage (n_configs,) float in [0, 1])
    """
    f = np.asarray(feasible, dtype=bool)
    cov = f.mean(axis=1) if f.shape[1] else np.zeros(f.shape[0])
    order = np.lexsort((np.arange(f.shape[0]), -cov))
    return order, cov


def blocking_constraints(failed, per_point) -> dict:
    """Points reachable by no configuration, grouped by the constraint most configurations
    violate there: ``{constraint name: point indices}`` (names of ``CONSTRAINT_BITS``).

    Parameters
    ----------
    failed : uint8 (n_configs, n_points)
        The map's failure bitmasks.
    per_point : int (n_points,)
        Feasible configurations per point.
    """
    from rcdpr.constraints.evaluate import CONSTRAINT_BITS

    zero = np.flatnonzero(np.asarray(per_point) == 0)
    if not zero.size:
        return {}
    fz = np.asarray(failed)[:, zero]
    names = list(CONSTRAINT_BITS)
    counts = np.stack([((fz & CONSTRAINT_BITS[n]) > 0).sum(axis=0) for n in names])
    reason = counts.argmax(axis=0)
    return {names[r]: zero[reason == r] for r in np.unique(reason)}


def _draw_scene(ax, problem, per_point, n_c, failed):
    """Top view: obstacles, path points coloured by feasible-configuration count."""
    import matplotlib.pyplot as plt

    from rcdpr.errors import ProblemError
    from rcdpr.plots.draw import (coords, draw_obstacles, draw_via_points,
                                  obstacle_legend_handles, scene_bounds, style_axes)
    from rcdpr.plots.scene import CONSTRAINT_COLORS, CONSTRAINT_LABELS, scene_obstacles

    if problem.path is None:
        raise ProblemError("path", "the problem has no path to draw the map on")
    path = problem.discretized_path()
    P = np.asarray(path.positions, float)
    if len(P) != len(per_point):
        raise ProblemError("path", f"has {len(P)} points, the map {len(per_point)}: not the "
                           "problem the map was computed for")
    obstacles = scene_obstacles(problem.environment)
    draw_obstacles(ax, obstacles, "top", labels="auto")
    sc = ax.scatter(*coords(P, "top"), c=per_point, cmap="viridis", vmin=0,
                    vmax=max(1, int(per_point.max())), s=10, zorder=6)
    for name, idx in blocking_constraints(failed, per_point).items():
        ax.scatter(*coords(P[idx], "top"), s=36, marker="x", color=CONSTRAINT_COLORS[name],
                   zorder=7, label=f"{len(idx)} points no configuration reaches; most fail: "
                                   f"{CONSTRAINT_LABELS[name]}")
    draw_via_points(ax, path.via_points, "top")
    lo, hi = scene_bounds(P, obstacles)
    style_axes(ax, "top", lo, hi, pad=0.2)
    cb = plt.colorbar(sc, ax=ax, fraction=0.04, pad=0.02)
    cb.set_label(f"feasible configurations (of {n_c})", fontsize=8)
    marks = ax.get_legend_handles_labels()[0]
    obs = obstacle_legend_handles(obstacles)
    ax.legend(handles=obs + marks, loc="upper center", bbox_to_anchor=(0.5, -0.08),
              ncol=1 if marks else 3, fontsize=7, frameon=False)
    ax.set_title("where along the path (top view)", fontsize=9)


def map_figure(fmap, *, title: str | None = None, top: int = 300, config_labels=None,
               problem=None):
    """The figure of :func:`plot_feasibility_map` (the caller closes it).

    Parameters
    ----------
    fmap : rcdpr.mapping.fmap.FeasibilityMap
    title : str, optional
    top : int
        Number of best-covering configurations drawn as rows.
    config_labels : callable(j) -> str, optional
        Label of configuration ``j`` (e.g. its design parameters) for the best few rows.
    problem : rcdpr.model.Problem, optional
        Adds the top view of the cell (obstacles, path points by feasible-configuration count).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    f = np.asarray(fmap.feasible, dtype=bool)
    n_c, n_p = f.shape
    order, cov = coverage_order(f)
    shown = order[:max(1, min(top, n_c))]
    img = f[shown].astype(np.uint8)
    per_point = f.sum(axis=0)

    scene = problem is not None
    fig = plt.figure(figsize=(19 if scene else 13, 7.5), dpi=110)
    gs = fig.add_gridspec(2, 3 if scene else 2, width_ratios=(4.2, 1.3) + ((3.0,) if scene else ()),
                          height_ratios=(3.2, 1.0), hspace=0.08, wspace=0.22)
    ax = fig.add_subplot(gs[0, 0])
    ax.imshow(img, aspect="auto", interpolation="nearest",
              cmap=ListedColormap(["#eeeeee", "#1b7837"]), vmin=0, vmax=1,
              extent=(-0.5, n_p - 0.5, len(shown) - 0.5, -0.5))
    ax.set_ylabel(f"best {len(shown)} of {n_c} configurations\n(sorted by coverage, best on top)")
    ax.tick_params(labelbottom=False)
    ticks = [0] + list(range(49, len(shown), 50))
    ax.set_yticks(ticks)
    ax.set_yticklabels([f"#{t + 1}" for t in ticks])
    ax.set_title(title or "Feasibility map F (dark: all constraints satisfied)")
    axp = fig.add_subplot(gs[1, 0], sharex=ax)
    axp.fill_between(np.arange(n_p), per_point, step="mid", color="#1b7837", alpha=0.8)
    axp.set_xlim(-0.5, n_p - 0.5)
    axp.set_ylim(0, max(1, per_point.max()) * 1.05)
    axp.set_xlabel("path point i (0-based)")
    axp.set_ylabel("feasible\nconfigurations")
    zero = np.flatnonzero(per_point == 0)
    if zero.size:
        axp.plot(zero, np.zeros_like(zero), "|", color="crimson", ms=10,
                 label=f"{zero.size} points reachable by no configuration")
    axh = fig.add_subplot(gs[0, 1])
    axh.hist(cov * 100.0, bins=np.linspace(0, 100, 41), orientation="horizontal", color="#4d4d4d")
    axh.set_xscale("symlog", linthresh=1)
    axh.set_ylabel("coverage of the path [%]")
    axh.set_xlabel("configurations")
    axh.set_ylim(0, 100)
    axh.set_title(f"coverage, all {n_c}\n(best {cov.max() * 100:.1f} %, "
                  f"{int((cov > 0).sum())} cover > 0)", fontsize=9)
    axt = fig.add_subplot(gs[1, 1])
    axt.axis("off")
    if zero.size:                  # the legend of the lower panel, beside it: never over the data
        axt.legend(*axp.get_legend_handles_labels(), loc="lower left", fontsize=7,
                   frameon=False, bbox_to_anchor=(-0.2, -0.15))
    k = min(5, len(shown))
    lines = ["best configurations (coverage):"]
    for rank, j in enumerate(shown[:k]):
        lab = f" {config_labels(int(j))}" if config_labels is not None else ""
        lines.append(f"#{rank + 1} C{int(j)}{lab}  {100 * cov[j]:.1f} %")
    axt.text(-0.15, 0.7, "\n".join(lines), va="top", ha="left", fontsize=7.5, family="monospace",
             transform=axt.transAxes)
    try:
        if scene:
            _draw_scene(fig.add_subplot(gs[:, 2]), problem, per_point, n_c, fmap.failed)
    except BaseException:
        plt.close(fig)
        raise
    return fig


def plot_feasibility_map(fmap, out_png, *, title: str | None = None, top: int = 300,
                         config_labels=None, problem=None) -> str:
    """Write :func:`map_figure` as a PNG (atomically) and return its path."""
    import matplotlib.pyplot as plt

    fig = map_figure(fmap, title=title, top=top, config_labels=config_labels, problem=problem)
    out_png = os.fspath(out_png)
    try:
        with atomic_path(out_png, ".png", make_parents=True) as tmp:
            fig.savefig(tmp, format="png", bbox_inches="tight")
    finally:
        plt.close(fig)
    return out_png
