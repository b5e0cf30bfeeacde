"""PNG of a plan in the spirit of the paper's Fig. 17: the feasibility map of the
configurations the plan uses, the plan overlaid, reconfiguration points marked.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rcdpr.atomic import atomic_savefig


def plot_plan(plan, feasible, path, title: str | None = None, extra_configs=()) -> Path:
    """Write the plan figure.

    Parameters
    ----------
    plan : rcdpr.planning.Plan
    feasible : array_like of bool, shape (n_configs, n_points)
        Map to draw (normally the cleaned map of Step VII).
    path : str or Path
        Output ``.png`` (written atomically).
    extra_configs : sequence of int
        Further configurations to show as rows.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    f = np.asarray(feasible, bool)
    a = np.asarray(plan.assignment)
    used = list(dict.fromkeys(int(s["config"]) for s in plan.steps))
    rows = used + [int(c) for c in extra_configs if int(c) not in used]
    n_p = f.shape[1]
    fig, ax = plt.subplots(figsize=(10, 1.6 + 0.45 * len(rows)), dpi=120)
    ax.imshow(f[rows].astype(int), aspect="auto", interpolation="nearest",
              cmap=ListedColormap(["#f2f2f2", "#a6d96a"]), vmin=0, vmax=1,
              extent=(-0.5, n_p - 0.5, len(rows) - 0.5, -0.5))
    ypos = {c: r for r, c in enumerate(rows)}
    for s in plan.steps:
        y = ypos[int(s["config"])]
        ax.plot([s["first"] - 0.5, s["last"] + 0.5], [y, y], color="#1f4e9c", lw=4,
                solid_capstyle="butt")
    sw = np.flatnonzero(a[1:] != a[:-1]) + 1
    for i, q in enumerate(sw):
        y0, y1 = ypos[int(a[q - 1])], ypos[int(a[q])]
        ax.plot([q, q], [y0, y1], color="#d7301f", lw=1.2, ls="--")
        ax.plot([q], [y1], "o", color="#d7301f", ms=5)
        n_ch = plan.steps[i + 1]["changes"]
        lab = f"i={q}" + (f" ({len(n_ch)})" if n_ch is not None else "")
        ax.annotate(lab, (q, y1), textcoords="offset points", xytext=(3, -10), fontsize=7,
                    color="#d7301f")
    ax.set_yticks(range(len(rows)))
    ax.set_yticklabels([f"C{c}" for c in rows], fontsize=8)
    ax.set_ylabel("configuration index j")
    ax.set_xlabel("path point index i (0-based, as in the plan JSON)")
    c = plan.costs
    mu1 = "n/a" if c.get("mu1") is None else str(c["mu1"])
    sub = (f"mu1={mu1}  mu2={c['mu2']:.4g} N  mu3={c['mu3'] * 1e3:.4g} mm  "
           f"mu4={c['mu4']:.4g} N  mu5={c['mu5']:.4g} N")
    ax.set_title((title or f"{plan.planner} planner, objective {plan.objective}") + "\n" + sub,
                 fontsize=9)
    ax.set_xlim(0.5, n_p + 0.5)
    fig.tight_layout()
    out = Path(path)
    try:
        atomic_savefig(fig, out)
    finally:
        plt.close(fig)
    return out
