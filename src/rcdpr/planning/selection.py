"""Step VII: configuration selection (paper §3.7, Fig. 7, eq. 13, Definition 4, Corollary 1).

Pipeline on the boolean feasibility map ``F`` (shape ``(n_configs, n_points)``, config-major):

(a) :func:`clean_map` — isolated feasible poses and clusters (maximal runs of consecutive
    feasible points of one configuration) of *fewer than* ``h1`` points become infeasible.
    A run of exactly ``h1`` points survives ("lower than a user defined threshold").
    Isolated poses are always removed, so the effective threshold is ``max(h1, 2)``.
    Points outside the path count as infeasible (a one-point run at a path end is isolated).
(b) :func:`feasible_fraction` — ``p_j`` of eq. 13 on the cleaned map; configurations with
    ``p_j < h2`` are filtered out (``p_j == h2`` is kept).
(c) :func:`dominance` — Definition 4: ``C_j`` is dominated when its feasible set is a subset
    of the feasible set of some ``C_k`` with ``p_j < p_k`` strictly, i.e. a *strict* subset.
    Configurations with identical maps are never dominated by each other; each class of
    identical maps is kept whole and reported, one representative (lowest index) being used
    for the combinatorics of (d)-(e).
(d) :func:`minimum_cover_size` — ``n_m``: exact minimum set cover by a 0/1 ILP (HiGHS through
    :func:`scipy.optimize.milp`), equivalent to the paper's increasing-``eta`` search.
(e) :func:`enumerate_covers` — every cover of size ``n_m`` by branch and bound on Python-int
    bitsets (branch on the first uncovered point, only on configurations covering it).
    If no combination covers the whole path, the target becomes the union of the dominant
    configurations, i.e. the largest coverable set, and the uncovered ranges are reported.

Large maps: (a)-(b) are row-wise, so :func:`clean_rows` runs them over blocks of
configurations of a (possibly on-disk, memmapped) map, with temporaries bounded by
:data:`BLOCK_CELLS`; (c)-(e) run on the filtered rows only (the reduced set). The result is the
same as cleaning the whole map at once (tested, also on random maps).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np
from scipy import sparse
from scipy.optimize import Bounds, LinearConstraint, milp

from rcdpr import admission
from rcdpr.deadline import poll
from rcdpr.errors import PlanningError, ProblemError
from rcdpr.planning.settings import DEFAULTS
from rcdpr.progress import ProgressCallback, Tracker

#: Polling periods of ``should_cancel`` in Step VII: distinct rows of the dominance loop, and
#: nodes of the cover search (each well under a millisecond of work on the case study).
POLL_ROWS = 256
POLL_NODES = 4096
_STAGE = "Step VII selection"


# ----------------------------------------------------------------------------------------- (a)
def runs(feasible) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Maximal runs of consecutive feasible points of every configuration.

    Parameters
    ----------
    feasible : array_like of bool, shape (n_configs, n_points)

    Returns
    -------
    config, start, stop : ndarray of int, shape (n_runs,)
        Run ``r`` covers points ``start[r] .. stop[r] - 1`` of configuration ``config[r]``;
        sorted by configuration then start.
    """
    f = np.asarray(feasible, dtype=bool)
    if f.ndim != 2:
        raise ProblemError("feasible", f"expected shape (n_configs, n_points), got {f.shape}")
    pad = np.zeros((f.shape[0], f.shape[1] + 2), dtype=np.int8)
    pad[:, 1:-1] = f
    d = np.diff(pad, axis=1)
    sr, sc = np.nonzero(d == 1)
    _, ec = np.nonzero(d == -1)
    return sr, sc, ec


def clean_map(feasible, h1: int) -> np.ndarray:
    """Step VII(a): remove isolated feasible poses and runs shorter than ``h1``.

    Parameters
    ----------
    feasible : array_like of bool, shape (n_configs, n_points)
    h1 : int
        Minimum run length kept (``>= 1``); a run of exactly ``h1`` points survives.
        Runs of one point (isolated feasible transitions) are removed whatever ``h1``.

    Returns
    -------
    ndarray of bool, shape (n_configs, n_points)
    """
    h1 = _check_h1(h1)
    f = np.asarray(feasible, dtype=bool)
    rc, start, stop = runs(f)
    keep = (stop - start) >= max(h1, 2)
    delta = np.zeros((f.shape[0], f.shape[1] + 1), dtype=np.int32)
    delta[rc[keep], start[keep]] = 1          # starts and stops of one row never coincide
    delta[rc[keep], stop[keep]] = -1
    return np.cumsum(delta, axis=1)[:, : f.shape[1]] > 0


#: Cells (configurations x points) cleaned at once by :func:`clean_rows`
#: (:data:`rcdpr.admission.SELECTION_BLOCK_CELLS`: ~100 MB of temporaries a block).
BLOCK_CELLS = admission.SELECTION_BLOCK_CELLS


def clean_rows(feasible, h1: int, block_cells: int = BLOCK_CELLS,
               progress: Optional[ProgressCallback] = None):
    """Step VII (a) and the counts of (b), block by block of configurations.

    Parameters
    ----------
    feasible : array_like of bool, shape (n_configs, n_points)
        May be a read-only memmap of an out-of-core map; it is read ``block_cells // n_points``
        rows at a time.
    h1 : int
        As :func:`clean_map`.
    block_cells : int
        Cells per block.
    progress : rcdpr.progress.ProgressCallback, optional
        Configurations cleaned, after every block (stage ``"Step VII selection: clusters"``).

    Returns
    -------
    cleaned : ndarray of bool, shape (n_configs, n_points)
        ``clean_map(feasible, h1)``, equal to it exactly (every step is row-wise).
    counts : ndarray of int, shape (n_configs,)
        Feasible points of every cleaned row.
    """
    h1 = _check_h1(h1)
    shape = np.shape(feasible)
    if len(shape) != 2:
        raise ProblemError("fmap.feasible", f"expected shape (n_configs, n_points), got {shape}")
    n_c, n_p = shape
    rows = int(max(1, min(n_c, block_cells // max(n_p, 1))))
    admission.check_memory("layout.parameters",
                           admission.estimate_selection_bytes(n_c, n_p, rows),
                           f"Step VII on the feasibility map ({n_c:,} configurations x {n_p:,} "
                           "points)", "use fewer parameter values or fewer path points")
    cleaned = np.empty((n_c, n_p), dtype=bool)
    counts = np.empty(n_c, dtype=np.int64)
    with Tracker(progress, f"{_STAGE}: clusters", n_c, "configurations") as tracker:
        for s in range(0, n_c, rows):
            e = min(s + rows, n_c)
            blk = clean_map(np.asarray(feasible[s:e], dtype=bool), h1)
            cleaned[s:e] = blk
            counts[s:e] = blk.sum(axis=1)
            tracker.update(e)
    return cleaned, counts


def _check_h1(h1) -> int:
    if isinstance(h1, bool) or not isinstance(h1, (int, np.integer)) or int(h1) < 1:
        raise ProblemError("h1", f"must be an integer >= 1 (minimum cluster size), got {h1!r}")
    return int(h1)


def _check_h2(h2) -> float:
    try:
        v = float(h2)
    except (TypeError, ValueError):
        raise ProblemError("h2", f"must be a number in [0, 1], got {h2!r}") from None
    if not (0.0 <= v <= 1.0):
        raise ProblemError("h2", f"must be in [0, 1] (fraction of feasible points), got {h2!r}")
    return v


# ----------------------------------------------------------------------------------------- (b)
def feasible_fraction(feasible) -> np.ndarray:
    """``p_j`` of eq. 13: fraction of the path points where configuration ``j`` is feasible.

    Parameters
    ----------
    feasible : array_like of bool, shape (n_configs, n_points)

    Returns
    -------
    ndarray of float, shape (n_configs,)
    """
    f = np.asarray(feasible, dtype=bool)
    return f.sum(axis=1) / max(f.shape[1], 1)


# ----------------------------------------------------------------------------------------- (c)
def pack_rows(feasible) -> np.ndarray:
    """Rows of a boolean matrix as bitsets of 64-bit words.

    Parameters
    ----------
    feasible : array_like of bool, shape (n, n_points)

    Returns
    -------
    ndarray of uint64, shape (n, ceil(n_points / 64))
    """
    f = np.asarray(feasible, dtype=bool)
    n_words = max(1, -(-f.shape[1] // 64))
    bits = np.zeros((f.shape[0], n_words * 64), dtype=bool)
    bits[:, : f.shape[1]] = f
    return np.ascontiguousarray(np.packbits(bits, axis=1, bitorder="little")).view(np.uint64)


def dominance(feasible, should_cancel=None, progress: Optional[ProgressCallback] = None):
    """Definition 4 / Corollary 1 on a (filtered) feasibility map.

    Algorithm: identical rows are merged (``numpy.unique`` on the packed rows) and the distinct
    rows sorted by decreasing number of feasible points. For a distinct row ``A`` the rows that
    contain it are exactly the AND of the column bitsets (bitset over rows) of ``A``'s feasible
    points; ``A`` is dominated iff that AND has a bit among the rows with strictly more
    feasible points (a prefix of the sorted order). Cost ``O(sum_A |A| * n / 64)`` word
    operations, a Python loop over distinct configurations (not over poses).

    Parameters
    ----------
    feasible : array_like of bool, shape (n, n_points)
    should_cancel : callable () -> bool, optional
        Polled every :data:`POLL_ROWS` distinct rows (:mod:`rcdpr.deadline`).
    progress : rcdpr.progress.ProgressCallback, optional
        Distinct rows done, every :data:`POLL_ROWS` of them (stage
        ``"Step VII selection: dominance"``).

    Returns
    -------
    dominated_by : ndarray of int, shape (n,)
        ``-1`` for a dominant row, else the row index of one dominating row
        (strict superset).
    class_id : ndarray of int, shape (n,)
        Rows with identical maps share a class id (``0 .. n_classes - 1``).
    representative : ndarray of int, shape (n_classes,)
        Lowest row index of each class.
    """
    f = np.asarray(feasible, dtype=bool)
    n = f.shape[0]
    if n == 0:
        e = np.zeros(0, dtype=np.intp)
        return e, e.copy(), e.copy()
    words = pack_rows(f)
    uniq, inv = np.unique(words, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    nu = len(uniq)
    rep_of_u = np.full(nu, n, dtype=np.intp)
    np.minimum.at(rep_of_u, inv, np.arange(n))
    counts = np.bitwise_count(uniq).sum(axis=1).astype(np.int64)
    srt = np.argsort(-counts, kind="stable")              # distinct rows, most feasible first
    rows = f[rep_of_u[srt]]                               # (nu, n_points)
    cs = counts[srt]
    colbits = pack_rows(rows.T)                           # (n_points, ceil(nu / 64)) over rows
    n_greater = np.searchsorted(-cs, -cs, side="left")    # rows with strictly more points
    dom_s = np.full(nu, -1, dtype=np.intp)
    tracker = Tracker(progress, f"{_STAGE}: dominance", nu, "distinct maps")
    for r in range(nu):
        if r % POLL_ROWS == 0:
            poll(should_cancel, _STAGE)
            tracker.update(r)
        g = int(n_greater[r])
        if g == 0:
            continue
        pts = np.flatnonzero(rows[r])
        if len(pts) == 0:
            dom_s[r] = 0
            continue
        sup = np.bitwise_and.reduce(colbits[pts], axis=0)   # rows containing row r
        bits = np.unpackbits(sup.view(np.uint8), bitorder="little")[:g]
        hit = np.flatnonzero(bits)
        if len(hit):
            dom_s[r] = hit[0]
    tracker.finish()
    dom_u = np.full(nu, -1, dtype=np.intp)
    dom_u[srt] = np.where(dom_s >= 0, srt[np.maximum(dom_s, 0)], -1)
    dominated_by = np.where(dom_u[inv] >= 0, rep_of_u[np.maximum(dom_u[inv], 0)], -1)
    order = np.argsort(rep_of_u, kind="stable")           # classes numbered by representative
    rank = np.empty(nu, dtype=np.intp)
    rank[order] = np.arange(nu)
    return dominated_by, rank[inv], rep_of_u[order]


# ----------------------------------------------------------------------------------------- (d)
def minimum_cover_size(cover, target=None, method: str = "auto",
                       should_cancel=None) -> tuple[int, np.ndarray]:
    """Minimum number of rows whose union covers ``target`` (exact 0/1 ILP, HiGHS).

    Parameters
    ----------
    cover : array_like of bool, shape (n, n_points)
        ``cover[r, i]``: row ``r`` covers point ``i``.
    target : array_like of bool, shape (n_points,), optional
        Points to cover; default the union of the rows (all coverable points).

    method : {"auto", "ilp", "search"}
        ``"ilp"``: 0/1 ILP with HiGHS. ``"search"``: greedy upper bound ``U``, then the bitset
        search of :func:`enumerate_covers` for a cover of size ``1, 2, ..`` (stops at the
        first). ``"auto"``: search when ``U <= 4`` (fast when the answer is small, the
        common case), else ILP.
    should_cancel : callable () -> bool, optional
        Polled by the search (:func:`enumerate_covers`); not during the ILP.

    Returns
    -------
    n_m : int
    chosen : ndarray of int, shape (n_m,)
        One minimum cover.
    """
    c = np.asarray(cover, dtype=bool)
    t = c.any(axis=0) if target is None else np.asarray(target, dtype=bool)
    if not t.any():
        return 0, np.zeros(0, dtype=np.intp)
    if (t & ~c.any(axis=0)).any():
        raise PlanningError("target points that no row covers")
    if method not in ("auto", "ilp", "search"):
        raise ProblemError("method", f"expected 'auto', 'ilp' or 'search', got {method!r}")
    if method != "ilp":
        unc, greedy = t.copy(), []
        while unc.any():
            k = int(np.argmax((c & unc).sum(axis=1)))
            greedy.append(k)
            unc &= ~c[k]
        if method == "search" or len(greedy) <= 4:
            for size in range(1, len(greedy)):
                found, _ = enumerate_covers(c, size, t, max_covers=1,
                                            should_cancel=should_cancel)
                if found:
                    return size, np.array(found[0], dtype=np.intp)
            return len(greedy), np.array(sorted(greedy), dtype=np.intp)
    a = sparse.csr_matrix(c[:, t].T.astype(np.float64))
    res = milp(np.ones(c.shape[0]), constraints=LinearConstraint(a, lb=1.0, ub=np.inf),
               integrality=np.ones(c.shape[0]), bounds=Bounds(0, 1))
    if res.x is None:  # pragma: no cover - cannot happen for a coverable target
        raise PlanningError(f"minimum cover ILP failed: {res.message}")
    chosen = np.flatnonzero(res.x > 0.5)
    return len(chosen), chosen


# ----------------------------------------------------------------------------------------- (e)
def _to_int(row) -> int:
    return int.from_bytes(np.packbits(np.asarray(row, bool), bitorder="little").tobytes(), "little")


def enumerate_covers(cover, size: int, target=None, max_covers: int = 100_000,
                     should_cancel=None):
    """All combinations of ``size`` rows that cover ``target`` (branch and bound on bitsets).

    Every cover must contain a row covering the first uncovered point ``p``; the search
    branches on those rows only, in order, excluding the rows of earlier siblings from
    later subtrees, so that each combination is produced exactly once. A subtree with ``r``
    rows left is pruned when ``r`` times the largest number of still-uncovered points one
    allowed row covers is below the number of uncovered points.

    Parameters
    ----------
    cover : array_like of bool, shape (n, n_points)
    size : int
        Combination size (``n_m``).
    target : array_like of bool, shape (n_points,), optional
        Default: the union of the rows.
    max_covers : int
        Stop after this many combinations.
    should_cancel : callable () -> bool, optional
        Polled every :data:`POLL_NODES` nodes of the search (:mod:`rcdpr.deadline`).

    Returns
    -------
    covers : list of tuple of int
        Sorted row indices of each covering combination, in lexicographic order.
    truncated : bool
        True when ``max_covers`` was reached.
    """
    c = np.asarray(cover, dtype=bool)
    t = c.any(axis=0) if target is None else np.asarray(target, dtype=bool)
    masks = [_to_int(r) for r in c]
    tmask = _to_int(t)
    by_point = [np.flatnonzero(col).tolist() for col in c.T]
    excluded = [False] * len(masks)
    out: list[tuple[int, ...]] = []
    state = {"truncated": False, "nodes": 0}

    def rec(uncov: int, r: int, chosen: list[int]):
        if state["truncated"]:
            return
        state["nodes"] += 1
        if state["nodes"] % POLL_NODES == 0:
            poll(should_cancel, _STAGE)
        if uncov == 0:
            out.append(tuple(sorted(chosen)))
            if len(out) >= max_covers:
                state["truncated"] = True
            return
        if r == 0:
            return
        p = (uncov & -uncov).bit_length() - 1
        cands = [k for k in by_point[p] if not excluded[k]]
        if r == 1:
            for k in cands:
                if uncov & ~masks[k] == 0:
                    rec(0, 0, chosen + [k])
            return
        need = uncov.bit_count()
        best = max(((masks[k] & uncov).bit_count() for k in range(len(masks)) if not excluded[k]),
                   default=0)
        if best * r < need:
            return
        newly = []
        for k in cands:
            rec(uncov & ~masks[k], r - 1, chosen + [k])
            excluded[k] = True
            newly.append(k)
        for k in newly:
            excluded[k] = False

    if size >= 0:
        rec(tmask, int(size), [])
    return sorted(out), state["truncated"]


def point_ranges(mask) -> list[tuple[int, int]]:
    """Maximal runs of True in a 1-D mask as inclusive ``(first, last)`` point pairs."""
    _, s, e = runs(np.asarray(mask, bool)[None, :])
    return [(int(a), int(b) - 1) for a, b in zip(s, e)]


# ------------------------------------------------------------------------------------ pipeline
@dataclass
class Selection:
    """Result of Step VII. All indices are global configuration indices of the input map.

    Attributes
    ----------
    h1, h2 : thresholds used.
    feasible : ndarray of bool, shape (n_configs, n_points)
        Cleaned map (step a) of every configuration.
    fraction : ndarray of float, shape (n_configs,)
        ``p_j`` (eq. 13) on the cleaned map.
    filtered : ndarray of int, shape (n_C',)
        Configurations with ``p_j >= h2`` (step b).
    dominant : ndarray of int, shape (n_d,)
        Filtered configurations not dominated (Corollary 1), every class member included.
    dominated : dict[int, int]
        Dominated configuration -> one configuration dominating it.
    classes : list of list of int
        Equivalence classes (identical cleaned maps) of the dominant configurations; the first
        member is the representative used in steps d-e.
    n_m : int
        Minimum number of configurations covering the coverable path (step d).
    covers : list of tuple of int
        Every combination of ``n_m`` representatives covering it (step e), i.e. the covering
        combinations counted per equivalence class.
    cover_configs : ndarray of int
        Representatives appearing in a cover.
    graph_configs : ndarray of int
        ``cover_configs`` with all members of their classes: the node set of Step VIII, i.e. the
        configurations in a covering combination counted per configuration (the paper's 57).

    Two counts of the covering combinations (``summary``): per equivalence class
    (``n_covers_per_class``, ``n_cover_classes``: one representative per group of identical
    maps) and per configuration, as the paper counts its 784 triplets from 57 configurations
    (``n_covers``, ``n_cover_configs``). A class cover ``(c_1 .. c_n_m)`` stands for the
    ``prod |c_k|`` configuration combinations that take one member of each class; no other
    combination of ``n_m`` configurations covers the path (two members of one class cover what
    one does, which would make a cover of ``n_m - 1``).
    complete : bool
        True when the covers cover the whole path.
    uncovered : list of (int, int)
        Inclusive point ranges no filtered configuration covers.
    truncated : bool
        The cover enumeration hit ``max_covers``.
    """

    h1: int
    h2: float
    feasible: np.ndarray
    fraction: np.ndarray
    filtered: np.ndarray
    dominant: np.ndarray
    dominated: dict
    classes: list
    n_m: int
    covers: list
    cover_configs: np.ndarray
    graph_configs: np.ndarray
    complete: bool
    uncovered: list
    truncated: bool = False
    meta: dict = field(default_factory=dict)

    @property
    def n_filtered(self) -> int:
        return len(self.filtered)

    @property
    def n_dominant(self) -> int:
        return len(self.dominant)

    @property
    def n_covers(self) -> int:
        """Covering combinations of ``n_m`` configurations, counted per configuration (the
        paper's convention, §4.2.1: 784): ``sum over class covers of prod |class|``.
        """
        size = {c[0]: len(c) for c in self.classes}
        return int(sum(int(np.prod([size[k] for k in cov], dtype=object)) for cov in self.covers))

    def summary(self) -> dict:
        """Counts of Step VII. ``n_covers`` / ``n_cover_configs`` count per configuration (the
        paper's 784 / 57), ``n_covers_per_class`` / ``n_cover_classes`` per equivalence class
        of identical maps (see the class docstring).
        """
        return {
            "h1": self.h1, "h2": self.h2, "n_configs": int(self.feasible.shape[0]),
            "n_points": int(self.feasible.shape[1]), "n_filtered": self.n_filtered,
            "n_dominant": self.n_dominant, "n_dominant_classes": len(self.classes),
            "n_m": self.n_m, "n_covers": self.n_covers,
            "n_cover_configs": int(len(self.graph_configs)),
            "n_covers_per_class": len(self.covers),
            "n_cover_classes": int(len(self.cover_configs)),
            "n_graph_configs": int(len(self.graph_configs)), "complete": self.complete,
            "uncovered": [list(r) for r in self.uncovered], "truncated": self.truncated,
        }


def select_configurations(fmap, h1: int = DEFAULTS.h1, h2: float = DEFAULTS.h2,
                          max_covers: int = 100_000, should_cancel=None, *,
                          block_cells: int = BLOCK_CELLS,
                          progress: Optional[ProgressCallback] = None) -> Selection:
    """Step VII (a)-(e) of §3.7 on a feasibility map.

    Parameters
    ----------
    fmap : rcdpr.mapping.fmap.FeasibilityMap or array_like of bool, shape (n_configs, n_points)
    h1 : int
        Minimum cluster size (default ``PlanSettings.h1``, §4.2.1).
    h2 : float
        Minimum fraction ``p_j`` of feasible points, in [0, 1] (default ``PlanSettings.h2``,
        §4.2.1).
    max_covers : int
        Cap of the cover enumeration.
    should_cancel : callable () -> bool, optional
        Polled between the sub-steps and inside (d)-(e) (:mod:`rcdpr.deadline`; a
        :class:`rcdpr.deadline.Deadline` raises its own error naming the stage).
    block_cells : int
        Cells cleaned at once (:func:`clean_rows`; bounds the memory of steps a-b).
    progress : rcdpr.progress.ProgressCallback, optional
        Progress of the sub-steps (stages ``"Step VII selection: clusters"``, ``": dominance"``
        and ``": covers"``; the last counts its two parts, the minimum cover and the
        enumeration).

    Returns
    -------
    Selection
        ``meta`` holds the time of each stage [s].
    """
    import time

    h1 = _check_h1(h1)
    h2 = _check_h2(h2)
    f = getattr(fmap, "feasible", fmap)
    if not isinstance(f, np.ndarray):
        f = np.asarray(f, dtype=bool)
    if f.ndim != 2:
        raise ProblemError("fmap.feasible", f"expected shape (n_configs, n_points), got {f.shape}")
    poll(should_cancel, _STAGE)
    t0 = time.perf_counter()
    cleaned, counts = clean_rows(f, h1, block_cells, progress)
    poll(should_cancel, _STAGE)
    n_p = f.shape[1]
    frac = counts / max(n_p, 1)
    # p_j >= h2 compared on counts so that p = 0.3 vs h2 = 0.3 does not suffer rounding
    filtered = np.flatnonzero(counts >= h2 * n_p - 1e-9 * max(n_p, 1))
    sub = cleaned[filtered]
    t1 = time.perf_counter()
    dom_by, class_id, reps = dominance(sub, should_cancel, progress)
    t2 = time.perf_counter()
    dominated = {int(filtered[i]): int(filtered[d]) for i, d in enumerate(dom_by) if d >= 0}
    is_dom = dom_by < 0
    dominant = filtered[is_dom]
    rep_local = [r for r in reps if dom_by[r] < 0]
    classes = [filtered[np.flatnonzero(class_id == class_id[r])].tolist() for r in rep_local]
    rep_global = np.array([c[0] for c in classes], dtype=np.intp)
    cov = cleaned[rep_global] if len(rep_global) else np.zeros((0, n_p), bool)
    union = cov.any(axis=0) if len(rep_global) else np.zeros(n_p, bool)
    complete = bool(union.all()) and n_p > 0
    poll(should_cancel, _STAGE)
    tracker = Tracker(progress, f"{_STAGE}: covers", 2, "parts")
    tracker.report()
    n_m, _ = minimum_cover_size(cov, union, should_cancel=should_cancel) if len(rep_global) \
        else (0, None)
    tracker.advance()
    poll(should_cancel, _STAGE)
    covers_local, truncated = enumerate_covers(cov, n_m, union, max_covers, should_cancel) \
        if n_m else ([], False)
    covers = [tuple(int(rep_global[k]) for k in c) for c in covers_local]
    cover_configs = np.array(sorted({k for c in covers for k in c}), dtype=np.intp)
    members = {c[0]: c for c in classes}
    graph_configs = np.array(sorted({m for k in cover_configs for m in members[int(k)]}),
                             dtype=np.intp)
    tracker.finish()
    t3 = time.perf_counter()
    return Selection(h1=h1, h2=h2, feasible=cleaned, fraction=frac, filtered=filtered,
                     dominant=dominant, dominated=dominated, classes=classes, n_m=int(n_m),
                     covers=covers, cover_configs=cover_configs, graph_configs=graph_configs,
                     complete=complete, uncovered=point_ranges(~union), truncated=truncated,
                     meta={"time_clusters_s": t1 - t0, "time_dominance_s": t2 - t1,
                           "time_covers_s": t3 - t2})
