"""Exact switch-cost transitions without an n x n matrix (exit-point changes, eq. 17)."""

from __future__ import annotations

from itertools import combinations

import numpy as np


class SwitchStructure:
    """Exact ``min_{c'} [W(c') + lam * sw(c', c)]`` for all ``c`` without an ``n x n`` matrix.

    ``sw(c', c) = m - s(c', c)`` where ``s`` counts the cables whose exit point is the same.
    For a subset ``S`` of cables let ``A_S(c) = min { W(c') : c' has the exit points of c on
    every cable of S }`` (a group-by minimum). Then

        min_{c'} W(c') + lam sw(c', c) = min_S A_S(c) + lam (m - |S|)

    exactly: the true shared set ``S*`` of the minimizer appears among the subsets, and every
    term is an upper bound of the true cost of its own minimizer (it shares at least ``S``).
    ``S = {}`` is the global minimum; ``S = all`` includes staying in ``c``. Subsets whose
    partition of the configurations equals the one of a larger subset are dropped (dominated),
    as are subsets whose groups are all singletons. The group minima of all subsets are one
    ``numpy.minimum.reduceat`` over a precomputed concatenated order.

    Parameters
    ----------
    groups : array_like of int, shape (n, m)
        Exit-point group of each configuration and cable (:func:`rcdpr.planning.costs.exit_point_groups`).
    """

    def __init__(self, groups):
        g = np.asarray(groups, dtype=np.intp)
        self.groups = g
        n, m = g.shape
        self.n, self.m = n, m
        seen = {}
        memo = {(): np.zeros(n, np.int64)}

        def labels(S):
            # canonical partition labels (numbered by first occurrence) of the rows g[:, S],
            # built from those of S[:-1] with 1-D uniques (no row-wise unique per subset)
            if S not in memo:
                prev = labels(S[:-1])
                col = g[:, S[-1]].astype(np.int64)
                code = prev * (int(col.max()) + 1) + col
                _, first, inv = np.unique(code, return_index=True, return_inverse=True)
                rank = np.empty(len(first), np.int64)
                rank[np.argsort(first, kind="stable")] = np.arange(len(first))
                memo[S] = rank[inv.reshape(-1)]
            return memo[S]

        for size in range(m, 0, -1):                      # larger subsets first
            for S in combinations(range(m), size):
                lab = labels(S) if n else np.zeros(0, np.int64)
                n_groups = int(lab.max()) + 1 if n else 0
                if n_groups == n and size < m:
                    continue                              # only singletons: dominated by S=all
                key = lab.tobytes()
                if key in seen:
                    continue                              # same partition as a larger subset
                seen[key] = (size, lab, n_groups)
        self.sizes = np.array([v[0] for v in seen.values()], dtype=np.intp)
        labs = [v[1] for v in seen.values()]
        orders, starts, glabs, off = [], [], [], 0
        for i, lab in enumerate(labs):
            o = np.argsort(lab, kind="stable")
            sl = lab[o]
            st = np.flatnonzero(np.r_[True, sl[1:] != sl[:-1]]) if n else np.zeros(0, np.intp)
            orders.append(o)
            starts.append(st + i * n)
            glabs.append(lab + off)
            off += len(st)
        self.order = np.concatenate(orders) if orders else np.zeros(0, np.intp)
        self.starts = np.concatenate(starts) if starts else np.zeros(0, np.intp)
        self.glab = np.stack(glabs) if glabs else np.zeros((0, n), np.intp)

    @property
    def n_subsets(self) -> int:
        return len(self.sizes)

    def transition(self, W, lam: float, kind: str | None = None) -> np.ndarray:
        """Best predecessor value of every configuration, per budget layer.

        Parameters
        ----------
        W : ndarray of float, shape (L, n)
            Value of each predecessor state per budget layer (``inf`` = not allowed). Layer
            ``b`` holds the best value using *at most* ``b`` budget units.
        lam : float
            Weight of one exit-point change.
        kind : {None, "changes", "reconfigurations"}
            What a switch consumes from the budget (``None``: no budget, ``L`` must be 1).

        Returns
        -------
        ndarray of float, shape (L, n)
            ``out[b, c] = min_{c', b'} W[b', c'] + lam * sw(c', c)`` over ``b' + use <= b``.
        """
        L = W.shape[0]
        m = self.m
        vals = W[:, self.order]
        mins = np.minimum.reduceat(vals, self.starts, axis=1) if self.starts.size else \
            np.zeros((L, 0))
        A = mins[:, self.glab]                             # (L, n_S, n)
        A += (lam * (m - self.sizes)).astype(float)[None, :, None]
        out = np.full(W.shape, np.inf)
        gmin = W.min(axis=1) + lam * m                     # S = {}: any predecessor
        if kind is None:
            out = A.min(axis=1) if A.shape[1] else out
            return np.minimum(out, gmin[:, None])
        use = (m - self.sizes) if kind == "changes" else (self.sizes < m).astype(np.intp)
        for u in np.unique(use):
            sel = use == u
            mu = A[:, sel].min(axis=1)
            if u < L:
                out[u:] = np.minimum(out[u:], mu[: L - u])
        u0 = m if kind == "changes" else 1
        if u0 < L:
            out[u0:] = np.minimum(out[u0:], gmin[: L - u0, None])
        return out


def transition_dense(W, switch, lam: float, kind: str | None = None) -> np.ndarray:
    """Reference of :meth:`SwitchStructure.transition` with the dense ``(n, n)`` switch matrix
    (plain numpy, ``O(L^2 n^2)``); used by the tests.
    """
    L, n = W.shape
    sw = np.asarray(switch)
    out = np.full((L, n), np.inf)
    if kind is None:
        use = np.zeros_like(sw)
    elif kind == "changes":
        use = sw
    else:
        use = (sw > 0).astype(np.intp)
    for b in range(L):
        for bp in range(b + 1):
            ok = use == (b - bp)
            cand = np.where(ok, W[bp][:, None] + lam * sw, np.inf)   # (c', c)
            out[b] = np.minimum(out[b], cand.min(axis=0))
        if b:
            out[b] = np.minimum(out[b], out[b - 1])
    return out
