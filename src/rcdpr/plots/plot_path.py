"""PNG of a task path in the spirit of the paper's Figs. 14-15 (3-D view + top view).

Covered segments solid red, supplementary traversals dashed orange (slightly offset so that a
repeated segment stays visible), via points green with the route order (1-based, as P_1...),
the discretized points as small dots, the environment's capsules (tubes) grey.
"""

from __future__ import annotations


import numpy as np

from rcdpr.atomic import atomic_savefig
from rcdpr.path import Path

__all__ = ["plot_path"]


def _labels(path: Path) -> dict[str, str]:
    """Via-point name -> 'name: 1,5,11' (route order, 1-based like the paper's P_k)."""
    order: dict[str, list[int]] = {}
    for k, name in enumerate(path.route):
        order.setdefault(name, []).append(k + 1)
    return {n: f"{n}: " + ",".join(map(str, ks)) for n, ks in order.items()}


def plot_path(path: Path, out, capsules=None, title: str = "") -> None:
    """Write a PNG of ``path`` to ``out`` atomically.

    Parameters
    ----------
    path : Path
        Result of :func:`rcdpr.path.build_path`.
    out : path-like
        PNG file name.
    capsules : tuple (p0 (n, 3), p1 (n, 3), radius (n,)) or None
        Obstacles (the structure's tubes) to draw.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    via = path.via_points
    labels = _labels(path)
    fig = plt.figure(figsize=(15, 7))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax2 = fig.add_subplot(1, 2, 2)

    if capsules is not None and len(capsules[0]):
        for a, b in zip(capsules[0], capsules[1]):
            ax3.plot(*np.c_[a, b], color="0.45", lw=3, solid_capstyle="round")
            ax2.plot([a[0], b[0]], [a[1], b[1]], color="0.55", lw=3)

    drawn = set()
    for a, b in path.segments[:path.n_covered]:
        pa, pb = via[a], via[b]
        lab = "covered segment" if "c" not in drawn else None
        drawn.add("c")
        ax3.plot(*np.c_[pa, pb], color="tab:red", lw=2, label=lab)
        ax2.plot([pa[0], pb[0]], [pa[1], pb[1]], color="tab:red", lw=2, label=lab)

    legs = list(zip(path.route[:-1], path.route[1:]))
    shift = 0.06
    for k, (a, b) in enumerate(legs):
        if not path.leg_supplementary[k]:
            continue
        pa, pb = via[a], via[b]
        d = pb - pa
        n = np.cross(d, [0, 0, 1.0])
        n = n / np.linalg.norm(n) if np.linalg.norm(n) > 1e-9 else np.array([1.0, 0, 0])
        off = shift * n
        lab = "supplementary" if "s" not in drawn else None
        drawn.add("s")
        ax3.plot(*np.c_[pa + off, pb + off], color="tab:orange", lw=2, ls="--", label=lab)
        ax2.plot([pa[0] + off[0], pb[0] + off[0]], [pa[1] + off[1], pb[1] + off[1]],
                 color="tab:orange", lw=2, ls="--", label=lab)

    P = path.positions
    ax3.scatter(P[:, 0], P[:, 1], P[:, 2], s=1, color="tab:blue", label=f"{path.n_points} path points")
    ax2.scatter(P[:, 0], P[:, 1], s=2, color="tab:blue")
    # route direction arrows at leg midpoints (top view)
    for a, b in legs:
        pa, pb = via[a][:2], via[b][:2]
        m = 0.5 * (pa + pb)
        d = pb - pa
        if np.linalg.norm(d) > 1e-6:
            ax2.annotate("", xy=m + 0.08 * d / np.linalg.norm(d), xytext=m,
                         arrowprops=dict(arrowstyle="->", color="tab:blue", lw=1.2))
    V = np.array([via[n] for n in labels])
    ax3.scatter(V[:, 0], V[:, 1], V[:, 2], s=40, color="tab:green", depthshade=False,
                label="via points (route order)")
    ax2.scatter(V[:, 0], V[:, 1], s=40, color="tab:green", zorder=5)
    start, end = path.route[0], path.route[-1]
    for name, text in labels.items():
        p = via[name]
        ax3.text(p[0], p[1], p[2] + 0.08, text, fontsize=7)
        # top view: lower and upper via points overlap; stack the labels by height
        dy = 0.12 if p[2] > 1.0 else -0.22
        ax2.text(p[0] + 0.05, p[1] + dy, text, fontsize=7)
    ax2.scatter(*via[start][:2], s=140, facecolors="none", edgecolors="k", zorder=6,
                label=f"start {start}" + (f", end {end} (square)" if end != start else " (= end)"))
    if end != start:
        ax2.scatter(*via[end][:2], s=140, marker="s", facecolors="none", edgecolors="k", zorder=6)
    ax3.set_xlabel("x [m]")
    ax3.set_ylabel("y [m]")
    ax3.set_zlabel("z [m]")
    lo, hi = P.min(0), P.max(0)
    if capsules is not None and len(capsules[0]):
        lo = np.minimum(lo, np.minimum(capsules[0].min(0), capsules[1].min(0)))
        hi = np.maximum(hi, np.maximum(capsules[0].max(0), capsules[1].max(0)))
    ax3.set_box_aspect(np.maximum(hi - lo, 0.2))
    ax3.view_init(elev=22, azim=-58)
    ax3.legend(loc="upper left", fontsize=8)
    ax2.set_aspect("equal")
    ax2.set_xlabel("x [m]")
    ax2.set_ylabel("y [m]")
    ax2.set_title("top view (labels: via point: visit numbers along the route)", fontsize=9)
    ax2.grid(alpha=0.3)
    ax2.legend(loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=3, fontsize=8)
    kind = "cycle" if path.closed else "open path"
    opts = "?" if path.route_options is None else str(path.route_options)
    fig.suptitle(f"{title}  Eulerian {kind}: length {path.length:.2f} m "
                 f"(segments {path.covered_length:.2f} m + supplementary "
                 f"{path.length - path.covered_length:.2f} m), {len(path.route)} via-point visits, "
                 f"route {path.route_index} of {opts if path.route_options else '>1000'}",
                 fontsize=10)
    fig.tight_layout()
    atomic_savefig(fig, out, dpi=110)
    plt.close(fig)
