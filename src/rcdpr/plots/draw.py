"""Matplotlib drawing of the scene of :mod:`rcdpr.plots.scene`, shared by every picture.

One function per thing drawn, each for both projections (``view="3d"`` on an Axes3D, ``"top"``
on a 2-D axes with x_b up and y_b to the left: the right-handed frame seen from above, looking
down -z_b): obstacles (every type, labelled), cables coloured by the constraint they violate,
via points with their names, and the axes styling. Every artist carries a ``gid`` (``obstacle:<kind>:<index>``,
``obstacle-label:<index>``, ``cable:<i>``, ``via:<name>``) so that the tests can count what a
picture shows.
"""

from __future__ import annotations

from typing import Iterable, Optional

import numpy as np

from rcdpr.errors import ProblemError
from rcdpr.plots.scene import (CABLE_OK_COLOR, CONSTRAINT_COLORS, CONSTRAINT_LABELS,
                               OBSTACLE_COLORS, OBSTACLE_KINDS, CableStates, Obstacle)

__all__ = ["VIEWS", "coords", "draw_obstacles", "draw_cables", "draw_via_points", "style_axes",
           "platform_outline", "draw_platform",
           "obstacle_legend_handles", "cable_legend_handles", "scene_bounds", "gids", "layout_overlaps",
           "MAX_3D_LABELS"]

VIEWS = ("3d", "top")
_LABEL_SIZE = 6.5


def _check_view(view: str) -> None:
    if view not in VIEWS:
        raise ProblemError("view", f"expected one of {list(VIEWS)}, got {view!r}")


def coords(points, view: str) -> tuple:
    """``(n, 3)`` world points -> the coordinate arrays of ``view`` (3 for "3d", 2 for "top")."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    return (p[:, 1], p[:, 0]) if view == "top" else (p[:, 0], p[:, 1], p[:, 2])


def _tri2d(tri: np.ndarray) -> np.ndarray:
    return tri[..., [1, 0]]                         # top view: (y, x)


#: Above this many obstacles the 3-D view leaves the labels to the top view (they would cover
#: the structure), and so do the small views of the map and plan pictures (``labels="auto"``;
#: the render and path pictures name every object).
MAX_3D_LABELS = 8


def draw_obstacles(ax, obstacles: Iterable[Obstacle], view: str, *, labels=True,
                   zorder: float = 1.0) -> list:
    """Draw every obstacle (to scale: its triangulated surface) and its label.

    In the top view the projected triangles are filled opaque in the type's colour, which is the
    object's exact silhouette; in the 3-D view the surface is drawn translucent. Labels of
    objects whose label points coincide in the top view (a tube above another) are joined
    (``"a / b"``); the 3-D view, and any view with ``labels="auto"``, labels only up to
    :data:`MAX_3D_LABELS` objects. Returns the created artists.
    """
    _check_view(view)
    obstacles = list(obstacles)
    artists = []
    for ob in obstacles:
        gid = f"obstacle:{ob.kind}:{ob.index}"
        if view == "top":
            from matplotlib.collections import PolyCollection

            art = PolyCollection(_tri2d(ob.triangles), facecolors=ob.color, edgecolors=ob.color,
                                 linewidths=0.3, zorder=zorder)
            ax.add_collection(art)
        else:
            from mpl_toolkits.mplot3d.art3d import Poly3DCollection

            art = Poly3DCollection(ob.triangles, facecolors=ob.color, edgecolors="none",
                                   alpha=0.45 if ob.kind != "capsule" else 0.7)
            ax.add_collection3d(art)
        art.set_gid(gid)
        artists.append(art)
    few = len(obstacles) <= MAX_3D_LABELS
    if not labels or (not few and (view == "3d" or labels == "auto")):
        return artists
    groups: dict = {}
    for ob in obstacles:
        p = ob.anchor
        key = (round(p[0], 2), round(p[1], 2)) + (() if view == "top" else (round(p[2], 2),))
        groups.setdefault(key, []).append(ob)
    for group in groups.values():
        p = group[0].anchor
        text = " / ".join(ob.label for ob in group)
        if view == "top":
            txt = ax.text(p[1], p[0], text, fontsize=_LABEL_SIZE, ha="center", va="center",
                          zorder=zorder + 5, color="black",
                          bbox=dict(boxstyle="round,pad=0.1", fc="white", ec="none", alpha=0.6))
        else:
            txt = ax.text(p[0], p[1], p[2] + 0.05, text, fontsize=_LABEL_SIZE, ha="center",
                          va="bottom", zorder=10)
        txt.set_gid("obstacle-label:" + ",".join(str(ob.index) for ob in group))
        artists.append(txt)
    return artists


def obstacle_legend_handles(obstacles: Iterable[Obstacle]) -> list:
    """One legend patch per obstacle type present, e.g. ``"mesh (1)"``."""
    from matplotlib.patches import Patch

    counts = {}
    for ob in obstacles:
        counts[ob.kind] = counts.get(ob.kind, 0) + 1
    return [Patch(facecolor=OBSTACLE_COLORS[k], label=f"{k} ({counts[k]})")
            for k in OBSTACLE_KINDS if k in counts]


def draw_cables(ax, states: CableStates, view: str, *, lw: float = 1.0) -> list:
    """Cables ``A_i -> B_i`` coloured by :func:`rcdpr.plots.scene.cable_color` and the
    platform attachment points ``B_i``. Returns the cable lines.
    """
    _check_view(view)
    lines = []
    for i, (a, b, col) in enumerate(zip(states.exit_points, states.platform_points,
                                        states.colors)):
        (ln,) = ax.plot(*coords(np.stack([a, b]), view), color=col,
                        lw=lw if col == CABLE_OK_COLOR else 1.8 * lw, zorder=6)
        ln.set_gid(f"cable:{i}")
        lines.append(ln)
    kw = {} if view == "top" else {"depthshade": False}
    ax.scatter(*coords(states.platform_points, view), s=6, color="black", zorder=6, **kw)
    return lines


def platform_outline(anchors, position, rotation) -> np.ndarray:
    """Edges of the platform: the convex hull of its anchor points ``B_i = t + R b_i``.

    Parameters
    ----------
    anchors : (m, 3) platform-frame anchor points b_i [m]
    position : (3,) platform position t [m]; rotation : (3, 3) R

    Returns
    -------
    ndarray, shape (e, 2, 3)
        The hull's edges in the base frame [m], each once; only edges between two faces that
        are not coplanar (the outline of a box, not its triangulation). Anchors in one plane
        (a flat platform) give their 2-D hull polygon; fewer than 3 distinct anchors no edge.
    """
    from scipy.spatial import ConvexHull, QhullError

    b = np.asarray(position, float) + np.asarray(anchors, float) @ np.asarray(rotation, float).T
    b = np.unique(np.round(b, 12), axis=0)
    if len(b) < 3:
        return np.empty((0, 2, 3))
    try:
        hull = ConvexHull(b)
    except QhullError:                              # coplanar: the hull in the plane
        c = b.mean(axis=0)
        _, _, vt = np.linalg.svd(b - c)
        try:
            ring = ConvexHull((b - c) @ vt[:2].T).vertices
        except QhullError:                          # collinear
            order = np.argsort((b - c) @ vt[0])
            return np.stack([b[order[0]], b[order[-1]]])[None]
        return np.stack([b[ring], b[np.roll(ring, -1)]], axis=1)
    edges = {}
    for f, simplex in enumerate(hull.simplices):
        for k in range(3):
            key = tuple(sorted((int(simplex[k]), int(simplex[(k + 1) % 3]))))
            edges.setdefault(key, []).append(f)
    normals = hull.equations[:, :3]
    keep = [e for e, fs in edges.items()
            if len(fs) != 2 or abs(float(normals[fs[0]] @ normals[fs[1]])) < 1.0 - 1e-9]
    return np.array([[b[i], b[j]] for i, j in keep]).reshape(-1, 2, 3)


def draw_platform(ax, edges: np.ndarray, view: str, *, color: str = "black") -> list:
    """The platform outline of :func:`platform_outline` (gid ``platform``)."""
    _check_view(view)
    out = []
    for k, e in enumerate(edges):
        (ln,) = ax.plot(*coords(e, view), color=color, lw=1.2, zorder=7,
                        label=None if k else "platform (hull of its anchors)")
        ln.set_gid("platform")
        out.append(ln)
    return out


def cable_legend_handles(states: Optional[CableStates], config: Optional[int] = None) -> list:
    """Legend lines: the configuration's exit points, then one line per cable colour used."""
    from matplotlib.lines import Line2D

    from rcdpr.constraints.evaluate import CONSTRAINT_BITS

    if states is None:
        return []
    out = [Line2D([], [], ls="none", marker="o", color="tab:green",
                  label="exit points" + (f" of configuration {config}" if config is not None
                                         else ""))]
    used = set(states.colors)
    if CABLE_OK_COLOR in used:
        out.append(Line2D([], [], color=CABLE_OK_COLOR, label="cable, no violation"))
    for name, col in CONSTRAINT_COLORS.items():
        if any(int(b) & CONSTRAINT_BITS[name] for b in states.bits) and col in used:
            out.append(Line2D([], [], color=col, lw=2, label=CONSTRAINT_LABELS[name]))
    return out


def draw_via_points(ax, via_points: dict, view: str, *, texts: Optional[dict] = None,
                    color: str = "tab:green") -> list:
    """Via points as dots with their names (or ``texts[name]``).

    In the top view the labels of via points within 0.15 m of each other horizontally go to
    alternate sides (the highest point's label on the right).
    """
    _check_view(view)
    out = []
    if not via_points:
        return out
    names = list(via_points)
    V = np.array([via_points[n] for n in names], dtype=float)
    kw = {} if view == "top" else {"depthshade": False}
    ax.scatter(*coords(V, view), s=28, color=color, edgecolors="white", linewidths=0.5,
               zorder=8, **kw)
    order = np.argsort(-V[:, 2], kind="stable")      # top view: the upper point's label on top
    rank = np.zeros(len(V), dtype=int)
    for k, a in enumerate(order):
        near = [b for b in order[:k] if np.linalg.norm(V[a, :2] - V[b, :2]) < 0.15]
        rank[a] = len(near)
    for k, (n, p) in enumerate(zip(names, V)):
        text = (texts or {}).get(n, n)
        if view == "top":
            left = rank[k] % 2 == 1                # neighbours alternate sides
            t = ax.annotate(text, (p[1], p[0]), textcoords="offset points",
                            xytext=(-4 if left else 4, 3 - 9 * (rank[k] // 2) - 6 * left),
                            ha="right" if left else "left", fontsize=_LABEL_SIZE,
                            color="darkgreen", zorder=9)
        else:
            t = ax.text(p[0], p[1], p[2] + 0.06, text, fontsize=_LABEL_SIZE, color="darkgreen",
                        zorder=11)
        t.set_gid(f"via:{n}")
        out.append(t)
    return out


def scene_bounds(*arrays) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned bounds (lo (3,), hi (3,)) of point arrays and obstacles."""
    pts = []
    for a in arrays:
        if a is None:
            continue
        if isinstance(a, Obstacle):
            pts.extend(a.bounds)
        elif isinstance(a, (list, tuple)) and a and isinstance(a[0], Obstacle):
            for ob in a:
                pts.extend(ob.bounds)
        else:
            a = np.asarray(a, dtype=float).reshape(-1, 3)
            if len(a):
                pts.append(a.min(axis=0))
                pts.append(a.max(axis=0))
    if not pts:
        return np.zeros(3), np.ones(3)
    P = np.array(pts)
    return P.min(axis=0), P.max(axis=0)


def style_axes(ax, view: str, lo, hi, *, pad: float = 0.1, elev: float = 22,
               azim: float = -60, zoom: float = 1.0) -> None:
    """Labels [m], limits ``lo``..``hi`` (+ ``pad`` in the top view), equal aspect; ``zoom``
    enlarges a 3-D box inside its axes.
    """
    _check_view(view)
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    if view == "top":
        ax.set_aspect("equal")
        ax.set_xlabel("y_b [m]")
        ax.set_ylabel("x_b [m]")
        # seen from above (-z_b) with x_b up, a right-handed frame has y_b pointing left
        ax.set_xlim(hi[1] + pad, lo[1] - pad)
        ax.set_ylim(lo[0] - pad, hi[0] + pad)
        ax.grid(True, lw=0.3, alpha=0.6)
        ax.set_axisbelow(True)
    else:
        ax.set_xlabel("x_b [m]")
        ax.set_ylabel("y_b [m]")
        ax.set_zlabel("z_b [m]")
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], hi[2])
        ax.set_box_aspect(tuple(np.maximum(hi - lo, 1e-3)), zoom=zoom)
        ax.view_init(elev=elev, azim=azim)


def layout_overlaps(fig) -> list[str]:
    """Legends that overlap an axes they do not belong to, or another legend (empty: none).

    Draws ``fig`` (Agg) to know the extents; an axes drawn without axis lines (``axis("off")``,
    a legend row) does not count.
    """
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    legends = [(lg, None) for lg in fig.legends]
    legends += [(ax.get_legend(), ax) for ax in fig.axes if ax.get_legend() is not None]
    boxes = [(ax, ax.get_window_extent(r)) for ax in fig.axes if ax.axison]
    out = []
    for k, (lg, owner) in enumerate(legends):
        b = lg.get_window_extent(r)
        for ax, ab in boxes:
            if ax is not owner and b.overlaps(ab):
                out.append(f"legend {k} overlaps axes {ax.get_title()!r}")
        for lg2, _ in legends[k + 1:]:
            if b.overlaps(lg2.get_window_extent(r)):
                out.append(f"legend {k} overlaps another legend")
    return out


def gids(fig) -> list[str]:
    """Every ``gid`` set on an artist of ``fig`` (for tests and checks)."""
    return [a.get_gid() for a in fig.findobj() if a.get_gid()]
