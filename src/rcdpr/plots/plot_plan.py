"""PNG of a plan in the spirit of the paper's Fig. 17 (§4.2), plus where it happens.

* top: the feasibility map of the configurations the plan uses, the plan overlaid (one colour per
  step), reconfiguration points marked;
* with the problem: a 3-D view and a top view of the path coloured by step, the reconfiguration
  points ``R1, R2, ...`` (point index, cables moved) and every obstacle (:mod:`rcdpr.plots.draw`);
* with a budget: the trade-off curve (best value of the criterion per budget, exact planner).

``mu2`` (capacity margin) is the one criterion that is maximized; every label says so
(:data:`COST_LABELS`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rcdpr.atomic import atomic_savefig
from rcdpr.errors import ProblemError

__all__ = ["plot_plan", "plan_figure", "COST_LABELS", "costs_line", "reconfiguration_points"]

#: Axis / legend text of each criterion (Table 2 of the paper); only mu2 is maximized.
COST_LABELS = {
    "mu1": "mu1 exit-point changes (minimized)",
    "mu2": "mu2 capacity margin [N] (maximized)",
    "mu3": "mu3_mm pose error [mm] (minimized)",
    "mu4": "mu4 tension norm [N] (minimized)",
    "mu5": "mu5 tension variation, std over the path [N] (minimized)",
}
_STEP_COLORS = ("#1f4e9c", "#6a3d9a", "#33a02c", "#b15928", "#e31a8c", "#1f9e89", "#a6761d",
                "#666666")
_RECONF_COLOR = "#d7301f"


def costs_line(costs: dict) -> str:
    """One line with the plan's costs as every output names them
    (:data:`rcdpr.planning.costs.REPORTED_COSTS`), mu2 marked "maximized".
    """
    from rcdpr.planning.costs import REPORTED_COSTS, reported_costs

    c = reported_costs(costs)
    return "   ".join(
        f"{name} = " + ("n/a" if c[name] is None else str(c[name]) if name == "mu1" else
                        f"{c[name]:.4g} {unit}") + (" (maximized)" if name == "mu2" else "")
        for name, key, _, unit in REPORTED_COSTS if name in c)


def reconfiguration_points(plan) -> list[dict]:
    """``[{"k": 1, "point": i, "cables": n or None, "from": j0, "to": j1}, ...]``: the first point
    of every step after the first (0-based point index, as in the plan file).
    """
    out = []
    for k, s in enumerate(plan.steps[1:], start=1):
        ch = s.changes
        out.append({"k": k, "point": s.first, "cables": None if ch is None else len(ch),
                    "from": plan.steps[k - 1].config, "to": s.config})
    return out


def _step_color(k: int) -> str:
    return _STEP_COLORS[k % len(_STEP_COLORS)]


def _draw_map(ax, plan, f, extra_configs):
    from matplotlib.colors import ListedColormap

    used = list(dict.fromkeys(s.config for s in plan.steps))
    rows = used + [int(c) for c in extra_configs if int(c) not in used]
    n_p = f.shape[1]
    ax.imshow(f[rows].astype(int), aspect="auto", interpolation="nearest",
              cmap=ListedColormap(["#f2f2f2", "#a6d96a"]), vmin=0, vmax=1,
              extent=(-0.5, n_p - 0.5, len(rows) - 0.5, -0.5))
    ypos = {c: r for r, c in enumerate(rows)}
    for k, s in enumerate(plan.steps):
        y = ypos[s.config]
        ax.plot([s.first - 0.5, s.last + 0.5], [y, y], color=_step_color(k), lw=4,
                solid_capstyle="butt")
    for r in reconfiguration_points(plan):
        q, y0, y1 = r["point"], ypos[r["from"]], ypos[r["to"]]
        ax.plot([q - 0.5, q - 0.5], [y0, y1], color=_RECONF_COLOR, lw=1.2, ls="--")
        ax.plot([q - 0.5], [y1], "o", color=_RECONF_COLOR, ms=5)
        lab = f"R{r['k']} i={q}" + (f" ({r['cables']} cables)" if r["cables"] is not None else "")
        ax.annotate(lab, (q, y1), textcoords="offset points", xytext=(3, -10), fontsize=7,
                    color=_RECONF_COLOR)
    ax.set_yticks(range(len(rows)))
    ax.set_yticklabels([f"C{c}" for c in rows], fontsize=8)
    ax.set_ylabel("configuration index j")
    ax.set_xlabel("path point index i (0-based, as in the plan JSON); green: feasible")
    ax.set_xlim(-0.5, n_p - 0.5)


def _draw_scene(ax3, ax2, plan, problem, positions):
    from matplotlib.lines import Line2D

    from rcdpr.plots.draw import (coords, draw_obstacles, draw_via_points,
                                  obstacle_legend_handles, scene_bounds, style_axes)
    from rcdpr.plots.scene import scene_obstacles

    obstacles = scene_obstacles(problem.environment)
    handles = []
    for ax, view in ((ax3, "3d"), (ax2, "top")):
        draw_obstacles(ax, obstacles, view, labels="auto")
        for k, s in enumerate(plan.steps):
            seg = positions[s.first: s.last + 2]      # up to the next step's first point
            (ln,) = ax.plot(*coords(seg, view), color=_step_color(k), lw=2.2, zorder=5)
            ln.set_gid(f"step:{k}")
        for r in reconfiguration_points(plan):
            p = positions[r["point"]]
            kw = {} if view == "top" else {"depthshade": False}
            sc = ax.scatter(*coords(p, view), s=70, marker="X", color=_RECONF_COLOR,
                            edgecolors="white", linewidths=0.6, zorder=9, **kw)
            sc.set_gid(f"reconfiguration:{r['k']}")
            text = f"R{r['k']}"
            if view == "top":
                ax.annotate(text, (p[1], p[0]), textcoords="offset points", xytext=(5, -12),
                            fontsize=8, color=_RECONF_COLOR, fontweight="bold", zorder=10)
            else:
                ax.text(p[0], p[1], p[2] + 0.08, text, fontsize=8, color=_RECONF_COLOR,
                        fontweight="bold", zorder=12)
        ax.scatter(*coords(positions[:1], view), s=40, color="black", marker="o", zorder=9,
                   **({} if view == "top" else {"depthshade": False}))
    draw_via_points(ax2, problem.discretized_path().via_points, "top")
    lo, hi = scene_bounds(positions, obstacles)
    style_axes(ax3, "3d", lo, hi, zoom=1.15)
    style_axes(ax2, "top", lo, hi, pad=0.2)
    ax3.set_title("path coloured by step, reconfigurations R1, R2, ...", fontsize=9)
    from rcdpr.plots.draw import MAX_3D_LABELS

    ax2.set_title("top view" if len(obstacles) <= MAX_3D_LABELS else
                  f"top view (names of the {len(obstacles)} obstacles: rcdpr render)", fontsize=9)
    for k, s in enumerate(plan.steps[:8]):
        handles.append(Line2D([], [], color=_step_color(k), lw=2.2,
                              label=f"step {k}: C{s.config} (i = {s.first}..{s.last})"))
    if len(plan.steps) > 8:
        handles.append(Line2D([], [], color="none", label=f"... {len(plan.steps) - 8} more steps"))
    handles.append(Line2D([], [], ls="none", marker="X", color=_RECONF_COLOR,
                          label="reconfiguration point"))
    handles.append(Line2D([], [], ls="none", marker="o", color="black", label="start (i = 0)"))
    return handles + obstacle_legend_handles(obstacles)


def _draw_tradeoff(ax, plan):
    key = plan.objective if plan.objective in plan.tradeoff[0] else "objective_value"
    b = np.array([t["budget"] for t in plan.tradeoff])
    v = np.array([t[key] for t in plan.tradeoff], dtype=float)
    scale, unit_key = (1e3, key) if key == "mu3" else (1.0, key)
    ax.step(b, v * scale, where="post", color="0.4", lw=1)
    ax.plot(b, v * scale, "o", color="#1f4e9c", ms=5, label="best plan within the budget")
    if plan.budget is not None:
        sel = b == min(plan.budget, b.max())
        ax.plot(b[sel], v[sel] * scale, "o", ms=11, mfc="none", mec=_RECONF_COLOR, mew=1.5,
                label=f"this plan (budget {plan.budget})")
    ax.set_xlabel(f"budget [{plan.budget_kind or 'reconfigurations'}]")
    ax.set_ylabel(COST_LABELS.get(unit_key, "objective value (minimized)"), fontsize=8)
    ax.set_title("trade-off: criterion vs budget", fontsize=9)
    ax.grid(alpha=0.3)
    ax.xaxis.get_major_locator().set_params(integer=True)
    ax.legend(fontsize=7, loc="best")


def plan_figure(plan, feasible, title: str | None = None, extra_configs=(), problem=None):
    """Build the plan figure (a matplotlib Figure; the caller closes it).

    Parameters
    ----------
    plan : rcdpr.planning.Plan
    feasible : array_like of bool, shape (n_configs, n_points)
        Map to draw (normally the cleaned map of Step VII).
    extra_configs : sequence of int
        Further configurations to show as rows.
    problem : rcdpr.model.Problem, optional
        Adds the 3-D and top views of the path by step with the reconfiguration points and the
        obstacles; its discretized path must have the plan's number of points.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    f = np.asarray(feasible, bool)
    positions = None
    if problem is not None:
        if problem.path is None:
            raise ProblemError("path", "the problem has no path to draw the plan on")
        positions = np.asarray(problem.discretized_path().positions, float)
        if len(positions) != plan.n_points:
            raise ProblemError("path", f"has {len(positions)} points, the plan "
                               f"{plan.n_points}: not the problem the plan was made for")
    n_rows = len(dict.fromkeys(s.config for s in plan.steps)) + len(extra_configs)
    strip = 1.1 + 0.4 * n_rows
    lower = positions is not None or bool(plan.tradeoff)
    fig = plt.figure(figsize=(15 if lower else 10, strip + (5.2 if lower else 0.9)), dpi=120)
    try:
        if lower:
            cols = ((1.3, 1.0) if positions is not None else ()) + ((0.8,) if plan.tradeoff else ())
            gs = fig.add_gridspec(3, len(cols), height_ratios=(strip, 4.2, 0.6),
                                  width_ratios=cols, hspace=0.5, wspace=0.22)
            ax = fig.add_subplot(gs[0, :])
        else:
            ax = fig.add_subplot(1, 1, 1)
        _draw_map(ax, plan, f, extra_configs)
        handles = []
        if positions is not None:
            ax3 = fig.add_subplot(gs[1, 0], projection="3d")
            ax2 = fig.add_subplot(gs[1, 1])
            handles = _draw_scene(ax3, ax2, plan, problem, positions)
        if plan.tradeoff:
            _draw_tradeoff(fig.add_subplot(gs[1, -1]), plan)
        if handles:                              # in its own row: never over an axes
            leg = fig.add_subplot(gs[2, :])
            leg.axis("off")
            leg.legend(handles=handles, loc="center", ncol=min(len(handles), 5), fontsize=8,
                       frameon=False)
        head = title or f"{plan.planner} planner, objective {plan.objective}"
        if plan.budget is not None:
            head += f", budget {plan.budget} {plan.budget_kind}"
        ax.set_title(head + "\n" + costs_line(plan.costs), fontsize=9)
        if not lower:
            fig.tight_layout()
    except BaseException:
        plt.close(fig)
        raise
    return fig


def plot_plan(plan, feasible, path, title: str | None = None, extra_configs=(), problem=None,
              ) -> Path:
    """Write :func:`plan_figure` to ``path`` (``.png``, atomically) and return the path."""
    import matplotlib.pyplot as plt

    fig = plan_figure(plan, feasible, title, extra_configs, problem)
    out = Path(path)
    try:
        atomic_savefig(fig, out, bbox_inches="tight")
    finally:
        plt.close(fig)
    return out
