"""Compiled kernels: a median-split AABB tree over the triangles of a mesh, and its walk.

Hand-written (numba) because it is built once per mesh of up to 5 M triangles and must not
allocate per node: the tree is flat arrays, built iteratively with an explicit stack. Used by
the cable-mesh decision (:mod:`rcdpr.constraints._mesh_kernels`) and by the inside test of
large meshes (:mod:`rcdpr.model._winding_kernel`), which both walk it with :func:`next_leaf`
(the leaves whose box a segment or a ray meets, :func:`line_meets_box`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Triangles per tree leaf.
LEAF_SIZE = 8
#: DFS stack entries: depth + 1 at most; a median split is at most log2(t) + 1 deep.
STACK = 130


@njit(cache=True)
def build_tree(tri, leaf_size):
    """Median-split AABB tree over triangles.

    Parameters
    ----------
    tri : float (t, 3, 3)
        Triangle vertices [m].
    leaf_size : int

    Returns
    -------
    lo, hi : float (n_nodes, 3)
        Node boxes (bounds of the vertices of the node's triangles) [m].
    left, right : int (n_nodes,)
        Children (-1 for a leaf).
    start, count : int (n_nodes,)
        A leaf's triangles are ``order[start:start + count]``.
    order : int (t,)
        Permutation of the triangles.
    """
    t = tri.shape[0]
    cen = np.empty((t, 3))
    for k in range(t):
        for a in range(3):
            cen[k, a] = (tri[k, 0, a] + tri[k, 1, a] + tri[k, 2, a]) / 3.0
    # a node is split only above leaf_size triangles, into halves of at least
    # (leaf_size + 1) // 2 each: at most t // that leaves, and twice as many nodes
    cap = 2 * (t // max(1, (leaf_size + 1) // 2)) + 1
    lo = np.empty((cap, 3))
    hi = np.empty((cap, 3))
    left = np.full(cap, -1, dtype=np.int64)
    right = np.full(cap, -1, dtype=np.int64)
    start = np.zeros(cap, dtype=np.int64)
    count = np.zeros(cap, dtype=np.int64)
    order = np.arange(t)
    n = 1
    start[0] = 0
    count[0] = t
    stack = np.empty(STACK, dtype=np.int64)  # depth + 1 entries at most
    sp = 0
    stack[sp] = 0
    sp += 1
    while sp > 0:
        sp -= 1
        node = stack[sp]
        s, c = start[node], count[node]
        for a in range(3):
            lo[node, a] = math.inf
            hi[node, a] = -math.inf
        clo = np.full(3, math.inf)
        chi = np.full(3, -math.inf)
        for k in range(s, s + c):
            q = order[k]
            for a in range(3):
                for v in range(3):
                    x = tri[q, v, a]
                    if x < lo[node, a]:
                        lo[node, a] = x
                    if x > hi[node, a]:
                        hi[node, a] = x
                if cen[q, a] < clo[a]:
                    clo[a] = cen[q, a]
                if cen[q, a] > chi[a]:
                    chi[a] = cen[q, a]
        if c <= leaf_size:
            continue
        axis = 0
        for a in range(1, 3):
            if chi[a] - clo[a] > chi[axis] - clo[axis]:
                axis = a
        sub = order[s:s + c].copy()
        key = np.empty(c)
        for k in range(c):
            key[k] = cen[sub[k], axis]
        srt = np.argsort(key, kind="mergesort")
        for k in range(c):
            order[s + k] = sub[srt[k]]
        half = c // 2
        start[n], count[n] = s, half
        start[n + 1], count[n + 1] = s + half, c - half
        stack[sp], stack[sp + 1] = n, n + 1
        sp += 2
        left[node] = n
        right[node] = n + 1
        n += 2
    return lo[:n].copy(), hi[:n].copy(), left[:n].copy(), right[:n].copy(), start[:n].copy(), \
        count[:n].copy(), order


@njit(cache=True, inline="always")
def line_meets_box(px, py, pz, dx, dy, dz, s_max, lo, hi, node, pad):
    """Whether the points ``p + s d``, ``0 <= s <= s_max``, meet the box ``lo[node]``,
    ``hi[node]`` grown by ``pad`` (slabs): a segment with ``s_max = 1``, a ray with ``inf``.
    """
    tmin, tmax = 0.0, s_max
    for a in range(3):
        if a == 0:
            p, d = px, dx
        elif a == 1:
            p, d = py, dy
        else:
            p, d = pz, dz
        bl, bh = lo[node, a] - pad, hi[node, a] + pad
        if d == 0.0:
            if p < bl or p > bh:
                return False
        else:
            t1, t2 = (bl - p) / d, (bh - p) / d
            if t1 > t2:
                t1, t2 = t2, t1
            if t1 > tmin:
                tmin = t1
            if t2 < tmax:
                tmax = t2
            if tmin > tmax:
                return False
    return True


@njit(cache=True, inline="always")
def next_leaf(stack, sp, px, py, pz, dx, dy, dz, s_max, pad, lo, hi, left):
    """The next leaf of a depth-first walk of the tree (:func:`build_tree`) over the nodes
    whose box grown by ``pad`` the segment or ray of :func:`line_meets_box` meets.

    ``stack[:sp]`` holds the nodes still to visit: start a walk with ``stack[0] = 0`` (the
    root) and ``sp = 1``, then call until the leaf is -1. A leaf's triangles are
    ``order[start[leaf]:start[leaf] + count[leaf]]``.

    Returns
    -------
    leaf : int
        -1 when the walk is over.
    sp : int
        The stack's new size.
    """
    while sp > 0:
        sp -= 1
        node = stack[sp]
        if not line_meets_box(px, py, pz, dx, dy, dz, s_max, lo, hi, node, pad):
            continue
        if left[node] >= 0:
            stack[sp] = left[node]
            stack[sp + 1] = left[node] + 1
            sp += 2
            continue
        return node, sp
    return -1, 0
