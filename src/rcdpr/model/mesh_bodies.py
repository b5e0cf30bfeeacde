"""The bodies of a triangle mesh and which of them enclose a solid.

A mesh as users draw it is often several bodies in one file (an L drawn as two overlapping
boxes, a CAD assembly exported as one STL). Such a mesh is not *watertight* in trimesh's sense
(an edge shared by two boxes has four faces), yet every body encloses a solid. The rule used
for "is a point inside the obstacle" (:meth:`rcdpr.model.environment.Mesh.contains`, and a
cable segment starting inside, :mod:`rcdpr.constraints.mesh`):

* a **body** is a set of triangles connected through shared vertices (after trimesh's vertex
  merge);
* a body is **closed** when its oriented triangles have no boundary: every edge is used as
  often from ``u`` to ``v`` as from ``v`` to ``u`` (self-intersections, shared edges and
  touching parts are allowed). The generalized winding number of a closed body is then an
  integer off its surface (Jacobson et al. 2013): 1 inside an outward-oriented body, -1 inside
  an inward-oriented one, 0 outside;
* a point is **inside the mesh** when it is inside any closed body: ``|w_body| > 1/2`` for one of
  them, computed only for the bodies whose bounding box holds the point;
* an **open** body (a hole, a missing face, a lone sheet, faces of inconsistent orientation)
  encloses nothing: it is reported
  (:func:`describe_open`, logged when the problem is loaded), cables are still checked against
  its triangles, but a point inside it is not refused.

For a watertight mesh of one body this is ``|w| > 1/2`` over all triangles, summed in file
order (the plain winding-number test).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Bodies", "mesh_bodies", "describe_open", "BODIES_KEY", "TREE_KEY"]

#: Key of the :class:`Bodies` in a world-frame ``trimesh.Trimesh``'s metadata
#: (:meth:`rcdpr.model.environment.Mesh.world_mesh`), so that the collision index does not
#: compute them again.
BODIES_KEY = "rcdpr_bodies"
#: ... and of its AABB tree (:func:`rcdpr.model._mesh_tree.build_tree`), once built.
TREE_KEY = "rcdpr_tree"


@dataclass(frozen=True)
class Bodies:
    """Bodies of a mesh (:func:`mesh_bodies`).

    Attributes
    ----------
    label : int (t,)
        Body of each triangle, 0 .. n - 1 in order of first triangle.
    triangles : int (n,)
        Triangles per body.
    boundary : int (n,)
        Boundary edges per body (edges not cancelled by an opposite one); 0: closed.
    """

    label: np.ndarray
    triangles: np.ndarray
    boundary: np.ndarray

    @property
    def count(self) -> int:
        return len(self.triangles)

    @property
    def closed(self) -> np.ndarray:
        """Bool (n,): the body has no boundary (encloses a solid)."""
        return self.boundary == 0

    def closed_order(self):
        """The closed bodies' triangles grouped by body: ``(order, start)``.

        ``order`` (k,) int indexes the mesh's triangles, body by body (file order within a
        body; for one closed body ``arange(t)``), ``start`` (n_closed + 1,) are the offsets.
        """
        keep = self.closed[self.label]
        if self.count == 1:
            order = np.arange(len(self.label)) if keep.all() else np.zeros(0, dtype=np.int64)
        else:
            order = np.flatnonzero(keep)
            order = order[np.argsort(self.label[order], kind="stable")]
        sizes = np.where(self.closed, self.triangles, 0)[self.closed]
        return order.astype(np.int64), np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)


def mesh_bodies(faces, n_vertices: int) -> Bodies:
    """Bodies of the triangles ``faces`` (t, 3) int over ``n_vertices`` vertices (module docstring).

    Memory: a few int64 arrays of the 3 t directed edges (~0.5 GB at 5 M triangles).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    t = len(f)
    nv = int(n_vertices)
    u = f.reshape(-1)                       # edges u -> v of each triangle, in order
    v = f[:, [1, 2, 0]].reshape(-1)
    graph = coo_matrix((np.ones(3 * t, dtype=np.int8), (u.astype(np.int32), v.astype(np.int32))),
                       shape=(nv, nv))
    _, vlabel = connected_components(graph, directed=False)
    del graph
    # bodies numbered in order of their first triangle
    raw = vlabel[f[:, 0]]
    _, first = np.unique(raw, return_index=True)
    body_of_raw = np.full(int(vlabel.max()) + 1, -1, dtype=np.int64)
    body_of_raw[raw[np.sort(first)]] = np.arange(len(first))
    label = body_of_raw[raw]
    del raw
    counts = np.bincount(label, minlength=len(first))
    # boundary: per undirected edge, (uses u -> v) - (uses v -> u) != 0; the self-loops of
    # degenerate triangles bound nothing
    real = u != v
    key = np.minimum(u, v)[real] * nv + np.maximum(u, v)[real]
    key *= 2
    key += u[real] < v[real]
    del real
    key.sort()
    undirected = key >> 1
    sign = (key & 1) * 2 - 1
    del key
    starts = np.flatnonzero(np.concatenate([[True], undirected[1:] != undirected[:-1]]))
    net = np.add.reduceat(sign, starts) if len(starts) else np.zeros(0, dtype=np.int64)
    open_lo = undirected[starts[net != 0]] // nv
    boundary = np.bincount(body_of_raw[vlabel[open_lo]], minlength=len(first)).astype(np.int64)
    return Bodies(label=label, triangles=counts.astype(np.int64), boundary=boundary)


def describe_open(bodies: Bodies, shown: str) -> str:
    """A one-line warning about the open bodies of a mesh ("" when every body is closed)."""
    open_ = np.flatnonzero(~bodies.closed)
    if open_.size == 0:
        return ""
    which = ", ".join(f"body {int(k)} ({int(bodies.triangles[k]):,} triangles, "
                      f"{int(bodies.boundary[k]):,} open edges)" for k in open_[:3])
    more = f" and {open_.size - 3} more" if open_.size > 3 else ""
    return (f"mesh {shown!r}: {open_.size} of {bodies.count} bodies are open ({which}{more}): "
            f"cables are checked against their triangles, but a platform point inside them is "
            f"not refused (close the surface, or orient its faces consistently, to make it a "
            f"solid)")
