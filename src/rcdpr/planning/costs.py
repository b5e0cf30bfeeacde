"""Step IX: cost functions mu1..mu5 (paper §3.9, eqs. 17-24) and objectives built from them.

Per-point counting convention (``docs/planning.md``): every path point is counted exactly once,
in the configuration assigned to it; a reconfiguration point belongs to the configuration the
robot switches *to*. With this convention the paper's eqs. 18, 22, 23 summed over the arcs of a
plan give the mean over the path of the capacity margin, the position error and the tension
norm of the assigned configurations:

* ``mu1`` (eq. 17): number of exit points whose position changes, summed over reconfigurations;
* ``mu2`` (eqs. 18-19): mean capacity margin ``S`` [N] — *maximized*. As a shortest-path weight
  each point contributes ``(S_max - S_{i,k}) / n_P >= 0``; since every plan covers every point
  once, the plan weight is ``S_max - mu2`` and the argmin is the argmax of ``mu2``;
* ``mu3`` (eq. 22): mean position error ``||delta t||_2`` [m];
* ``mu4`` (eq. 23): mean tension norm ``||tau||_2`` [N];
* ``mu5`` (eq. 24): tension variation. Not additive. The paper planner uses the per-arc
  weighted standard deviation of eq. 24 (population std over the arc's points times
  ``len / n_P``); every plan also reports the true value, the standard deviation of the tension
  norm over the whole path (``mu5``), next to the paper's sum (``mu5_paper``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from rcdpr.errors import ProblemError
from rcdpr.mapping.fmap import take_rows

COST_NAMES = ("mu1", "mu2", "mu3", "mu4", "mu5")
#: metric of the feasibility map behind each additive cost
METRIC = {"mu2": "capacity_margin", "mu3": "position_error", "mu4": "tension_norm",
          "mu5": "tension_norm"}
MAXIMIZED = {"mu2"}


@dataclass(frozen=True)
class Objective:
    """A planning objective.

    ``kind`` is ``"single"``, ``"lex"`` or ``"weighted"``; ``terms`` the cost names in order;
    ``weights`` the user weights of a weighted sum divided by the largest of them (the same
    optimum; huge weights cannot overflow) — lexicographic weights are derived by
    :func:`scalarize`.
    """

    kind: str
    terms: tuple
    weights: tuple
    text: str

    @property
    def primary(self) -> str:
        return self.terms[0]


def parse_objective(text: str) -> Objective:
    """Parse ``mu1..mu5``, ``lex:mu1,mu2`` or ``weighted:mu1=1,mu4=0.01``.

    Lexicographic objectives must be ``lex:mu1,<one of mu2..mu5>`` (or a single name): the
    primary ``mu1`` is integer-valued, which makes the scalarization of :func:`scalarize` exact.

    Raises
    ------
    ProblemError
        Field ``cost`` for an unknown name or a malformed specification.
    """
    if not isinstance(text, str) or not text.strip():
        raise ProblemError("cost", f"expected a cost name like mu1, got {text!r}")
    t = text.strip()

    def name(n):
        n = n.strip()
        if n not in COST_NAMES:
            raise ProblemError("cost", f"unknown cost {n!r} in {text!r}; known: "
                               + ", ".join(COST_NAMES))
        return n

    if t.startswith("lex:"):
        terms = tuple(name(n) for n in t[4:].split(","))
        if len(set(terms)) != len(terms):
            raise ProblemError("cost", f"repeated cost in {text!r}")
        if len(terms) > 2 or (len(terms) == 2 and terms[0] != "mu1"):
            raise ProblemError("cost", f"lexicographic objectives must be lex:mu1,<mu2..mu5>, "
                               f"got {text!r}")
        return Objective("lex" if len(terms) == 2 else "single", terms,
                         (1.0,) * len(terms), t)
    if t.startswith("weighted:"):
        terms, weights = [], []
        for part in t[9:].split(","):
            m = re.fullmatch(r"\s*(\w+)\s*=\s*([^=]+?)\s*", part)
            if not m:
                raise ProblemError("cost", f"expected name=weight in {text!r}, got {part!r}")
            n = name(m.group(1))
            try:
                w = float(m.group(2))
            except ValueError:
                raise ProblemError("cost", f"weight of {n} is not a number: {m.group(2)!r}") \
                    from None
            if not np.isfinite(w) or w < 0:
                raise ProblemError("cost", f"weight of {n} must be finite and >= 0, got {w}")
            if n in terms:
                raise ProblemError("cost", f"repeated cost {n} in {text!r}")
            terms.append(n)
            weights.append(w)
        if not terms:
            raise ProblemError("cost", f"no terms in {text!r}")
        top = max(weights)
        if not top > 0:
            raise ProblemError("cost", f"every weight of {text!r} is 0; give at least one > 0")
        # normalized by the largest weight: the same plan (a positive scaling of the sum), and
        # weights near the float range (1e308) cannot overflow the arc costs
        return Objective("weighted", tuple(terms), tuple(w / top for w in weights), t)
    return Objective("single", (name(t),), (1.0,), t)


# ------------------------------------------------------------------------------- exit points
def exit_point_groups(exit_points, atol: float = 1e-9) -> np.ndarray:
    """Per cable, an integer id of the exit-point position (equal id <=> same position).

    Parameters
    ----------
    exit_points : array_like, shape (n, m, 3)
        ``a_{i,c}^b`` of every configuration [m].
    atol : float
        Positions are compared after rounding to multiples of ``atol`` [m].

    Returns
    -------
    ndarray of int, shape (n, m)
    """
    a = np.asarray(exit_points, dtype=float)
    if a.ndim != 3 or a.shape[2] != 3:
        raise ProblemError("exit_points", f"expected shape (n, m, 3), got {a.shape}")
    if not np.isfinite(a).all():
        raise ProblemError("exit_points", "contains non-finite values")
    q = np.round(a / atol).astype(np.int64)
    out = np.empty(a.shape[:2], dtype=np.intp)
    for c in range(a.shape[1]):                     # loop over cables (m ~ 8), not poses
        # the rank of each coordinate among its distinct values, combined into one integer in
        # lexicographic order: the same labels as np.unique(q[:, c], axis=0), ~10x faster
        # (a 1-D unique instead of a row sort; 352,836 configurations: 0.1 s per cable)
        code = np.zeros(len(q), dtype=np.int64)
        for k in range(3):
            u, r = np.unique(q[:, c, k], return_inverse=True)
            code = code * len(u) + r.reshape(-1)    # < n^3 <= 2^63 for n <= 2 M rows
        _, inv = np.unique(code, return_inverse=True)
        out[:, c] = inv.reshape(-1)
    return out


def moved_cables(exit_a, exit_b, atol: float = 1e-9) -> np.ndarray:
    """Which cables' exit points move in a reconfiguration.

    Parameters
    ----------
    exit_a, exit_b : array_like, shape (..., m, 3)
        Exit points before and after [m] (broadcast).
    atol : float
        Positions are compared after rounding to multiples of ``atol`` [m] — the same rule
        as :func:`exit_point_groups`, so both always agree on what moved.

    Returns
    -------
    ndarray of bool, shape (..., m)
    """
    a = np.round(np.asarray(exit_a, dtype=float) / atol)
    b = np.round(np.asarray(exit_b, dtype=float) / atol)
    return (a != b).any(axis=-1)


def exit_point_changes(exit_a, exit_b, atol: float = 1e-9) -> np.ndarray:
    """``mu1`` of one reconfiguration (eq. 17): number of exit points that move
    (:func:`moved_cables`, same parameters).

    Returns
    -------
    ndarray of int, shape (...)
    """
    return moved_cables(exit_a, exit_b, atol).sum(axis=-1)


def switch_matrix(groups) -> np.ndarray:
    """Dense matrix of exit-point changes (``mu1`` of eq. 17) between every two configurations.

    Parameters
    ----------
    groups : array_like of int, shape (n, m)
        Exit-point groups of :func:`exit_point_groups` (small ``n`` only: ``n^2 m`` work).

    Returns
    -------
    ndarray of int, shape (n, n)
        ``[j, k]``: number of cables whose exit point differs between ``C_j`` and ``C_k``.
    """
    g = np.asarray(groups)
    return (g[:, None, :] != g[None, :, :]).sum(axis=2)


# ------------------------------------------------------------------------------- metrics
def check_metrics(fmap, configs, names) -> None:
    """Raise :class:`ProblemError` when a metric needed by ``names`` is non-finite at a
    feasible entry of the rows ``configs`` (no silent NaN).
    """
    f = take_rows(fmap.feasible, configs)
    for n in set(names) - {"mu1"}:
        attr = METRIC[n]
        v = np.asarray(take_rows(getattr(fmap, attr), configs), dtype=float)
        bad = f & ~np.isfinite(v)
        if bad.any():
            r, i = np.argwhere(bad)[0]
            raise ProblemError(f"fmap.{attr}[{int(configs[r])}, {int(i)}]",
                               f"is {v[r, i]} at a feasible pose; the cost {n} needs a finite "
                               f"value wherever the configuration is feasible")


def point_cost(fmap, configs, feasible, name: str, s_max: float | None = None) -> np.ndarray:
    """Per-point shortest-path weight of an additive cost (eqs. 18, 22, 23 per point).

    Parameters
    ----------
    fmap : FeasibilityMap
    configs : array_like of int, shape (n_k,)
        Rows of the map.
    feasible : array_like of bool, shape (n_k, n_points)
        Reduced map; the weight is 0 outside it (never read there by the planners).
    name : {"mu2", "mu3", "mu4"}
    s_max : float, optional
        Reference of the maximized ``mu2`` (default: max ``S`` over ``feasible``).

    Returns
    -------
    ndarray of float, shape (n_k, n_points)
        ``x / n_P`` for ``mu3``, ``mu4``; ``(S_max - S) / n_P`` for ``mu2``.
    """
    if name not in ("mu2", "mu3", "mu4"):  # mu1 is per switch, mu5 is not additive per point
        raise ProblemError("cost", f"{name!r} has no per-point weight; expected mu2, mu3 or mu4")
    f = np.asarray(feasible, bool)
    v = np.asarray(take_rows(getattr(fmap, METRIC[name]), configs), dtype=float)
    v = np.where(f, v, 0.0)
    if name == "mu2":
        if s_max is None:
            s_max = float(v[f].max()) if f.any() else 0.0
        v = np.where(f, s_max - v, 0.0)
    return v / f.shape[1]


def arc_cost(name: str, graph, fmap, switch=None, s_max=None) -> np.ndarray:
    """Cost of every arc of a :class:`rcdpr.planning.graph.ReconfigurationGraph` (eqs. 17-24).

    Compiled loops over the arcs (:mod:`rcdpr.planning._kernels`); :func:`arc_cost_reference`
    is the plain-numpy equivalent.

    Parameters
    ----------
    name : {"mu1", "mu2", "mu3", "mu4", "mu5"}
    graph : ReconfigurationGraph
    fmap : FeasibilityMap
        Full map; rows ``graph.configs`` are used.
    switch : ndarray of int, shape (n_k, n_k)
        Exit-point changes between the graph's configurations (needed for ``mu1``).
    s_max : float, optional
        Reference of ``mu2`` (see :func:`point_cost`).

    Returns
    -------
    ndarray of float, shape (n_arcs,)
        ``mu1``: changes of the reconfiguration at the arc's target node ``N_{i',k,k'}``
        (0 into end nodes and for virtual arcs). ``mu2..mu4``: sum of the per-point weights over
        the arc's half-open cover. ``mu5``: eq. 24 with the population standard deviation over
        the cover (Welford), times ``len / n_P``.
    """
    from rcdpr.planning import _kernels as K

    g = graph
    out = np.empty(g.n_arcs)
    i64 = lambda a: np.ascontiguousarray(a, dtype=np.int64)  # noqa: E731 - no copy if int64
    if name == "mu1":
        if switch is None:
            raise ProblemError("configurations", "mu1 needs the exit points of the configurations")
        K.arc_mu1(i64(g.arc_dst), i64(g.arc_config), i64(g.node_from), i64(g.node_to),
                  np.ascontiguousarray(switch, dtype=float), out)
        return out
    if name in ("mu2", "mu3", "mu4"):
        w = point_cost(fmap, g.configs, g.feasible, name, s_max)
        cs = np.zeros((w.shape[0], w.shape[1] + 1))
        np.cumsum(w, axis=1, out=cs[:, 1:])
        K.arc_prefix(i64(g.arc_config), i64(g.arc_start), i64(g.arc_stop), cs, out)
        return out
    if name == "mu5":
        x = np.where(g.feasible, np.asarray(take_rows(fmap.tension_norm, g.configs), float), 0.0)
        K.arc_std(i64(g.arc_config), i64(g.arc_start), i64(g.arc_stop),
                  np.ascontiguousarray(x), g.n_points, out)
        return out
    raise ProblemError("cost", f"unknown cost {name!r}")


def arc_cost_reference(name: str, graph, fmap, switch=None, s_max=None) -> np.ndarray:
    """Plain-numpy reference of :func:`arc_cost` (eqs. 17-24; prefix sums and a two-pass
    standard deviation for mu5 instead of Welford walks): same parameters and returns.
    """
    g = graph
    real = g.arc_config >= 0
    out = np.zeros(g.n_arcs)
    if name == "mu1":
        if switch is None:
            raise ProblemError("configurations", "mu1 needs the exit points of the configurations")
        tf, tt = g.node_from[g.arc_dst], g.node_to[g.arc_dst]
        mid = real & (tt >= 0)
        out[mid] = np.asarray(switch)[tf[mid], tt[mid]]
        return out
    k, s, e = g.arc_config[real], g.arc_start[real], g.arc_stop[real]
    if name in ("mu2", "mu3", "mu4"):
        w = point_cost(fmap, g.configs, g.feasible, name, s_max)
        cs = np.zeros((w.shape[0], w.shape[1] + 1))
        np.cumsum(w, axis=1, out=cs[:, 1:])
        out[real] = cs[k, e] - cs[k, s]
        return out
    if name == "mu5":
        from rcdpr.planning.graph import _expand

        x = np.where(g.feasible, np.asarray(take_rows(fmap.tension_norm, g.configs), float), 0.0)
        c1 = np.zeros((x.shape[0], x.shape[1] + 1))
        np.cumsum(x, axis=1, out=c1[:, 1:])
        n = e - s
        mean = (c1[k, e] - c1[k, s]) / n
        # two-pass variance over the concatenated covers (no E[x^2] - E[x]^2 cancellation)
        pts = _expand(s, n)
        arc = np.repeat(np.arange(len(n)), n)
        dev = (x[k[arc], pts] - mean[arc]) ** 2
        var = np.add.reduceat(dev, np.r_[0, np.cumsum(n)[:-1]]) / n if len(n) else n
        out[real] = np.sqrt(var) * n / g.n_points
        return out
    raise ProblemError("cost", f"unknown cost {name!r}")


def plan_costs(fmap, assignment, groups=None) -> dict:
    """The five costs of a plan given its per-point assignment (Table 2 columns, eqs. 17-24).

    With the per-point convention of the module docstring, ``mu2``..``mu4`` are the path means
    of eqs. 18, 22, 23 and ``mu5`` is the standard deviation of the tension norm over the whole
    path (the true tension variation; eq. 24 summed per segment is :func:`mu5_paper`).

    Parameters
    ----------
    fmap : FeasibilityMap
    assignment : array_like of int, shape (n_points,)
        Global configuration index used at each point.
    groups : ndarray of int, shape (n_configs_or_more, m), optional
        Exit-point groups of :func:`exit_point_groups` indexed by global configuration.

    Returns
    -------
    dict
        ``mu1`` (exit-point changes, int or None without exit points), ``mu2`` [N], ``mu3`` [m],
        ``mu4`` [N], ``mu5`` [N] (std of the tension norm over the path), ``n_switches``
        (configuration changes along the assignment) and ``n_reconfigurations`` (those that move
        at least one exit point; ``n_switches`` without ``groups``).
    """
    a = np.asarray(assignment, dtype=np.intp)
    pts = np.arange(len(a))
    sw = np.flatnonzero(a[1:] != a[:-1])
    out = {"n_switches": int(len(sw))}
    if groups is not None:
        g = np.asarray(groups)
        ch = (g[a[sw]] != g[a[sw + 1]]).sum(axis=1)
        out["mu1"] = int(ch.sum())
        out["n_reconfigurations"] = int((ch > 0).sum())
    else:
        out["mu1"] = None
        out["n_reconfigurations"] = int(len(sw))
    s = np.asarray(fmap.capacity_margin, float)[a, pts]
    d = np.asarray(fmap.position_error, float)[a, pts]
    t = np.asarray(fmap.tension_norm, float)[a, pts]
    out["mu2"] = float(s.mean())
    out["mu3"] = float(d.mean())
    out["mu4"] = float(t.mean())
    out["mu5"] = float(t.std())
    return out


def segments(assignment) -> list[tuple[int, int, int]]:
    """Runs of one configuration in an assignment (the plan's steps).

    Parameters
    ----------
    assignment : array_like of int, shape (n_points,)
        Configuration used at each point.

    Returns
    -------
    list of (int, int, int)
        ``(config, first, last)`` per run, ``first .. last`` inclusive 0-based points, in order.
    """
    a = np.asarray(assignment)
    cut = np.flatnonzero(a[1:] != a[:-1]) + 1
    st = np.r_[0, cut]
    en = np.r_[cut, len(a)] - 1
    return [(int(a[s]), int(s), int(e)) for s, e in zip(st, en)]


def mu5_paper(fmap, assignment) -> float:
    """Sum over the plan's segments of eq. 24, the value the paper planner minimizes.

    Parameters
    ----------
    fmap : FeasibilityMap
        ``tension_norm`` [N] is read at ``(assignment[i], i)``.
    assignment : array_like of int, shape (n_points,)
        Global configuration used at each point.

    Returns
    -------
    float
        ``sum_segments std(||tau||_2 over the segment) * len / n_P`` [N] (population std).
    """
    a = np.asarray(assignment)
    t = np.asarray(fmap.tension_norm, float)
    tot = 0.0
    for c, s, e in segments(a):
        x = t[c, s: e + 1]
        tot += float(x.std()) * len(x) / len(a)
    return tot
