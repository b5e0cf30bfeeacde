"""Obstacles of the workspace (Step IV, paper §3.5.3): spheres, capsules, cylinders, boxes, meshes.

Besides the world-frame arrays the cable-environment distances of
:mod:`rcdpr.constraints.collision` take, every object answers :meth:`contains` (is a point
strictly inside the solid?), used to refuse a path point of the platform inside an obstacle
(:meth:`Environment.first_inside`), and has a :meth:`Environment.label` for messages.
"""

from __future__ import annotations

import hashlib
import logging
import os
import pathlib
from typing import Annotated, Any, Literal, Optional, Union

import numpy as np
from pydantic import BeforeValidator, Field, PrivateAttr, ValidationInfo, model_validator

from rcdpr import admission
from rcdpr.errors import ProblemError
from rcdpr.model.files import read_confined, real_path
from rcdpr.model.fields import PositiveFloat, Vec3, _is_number, _Strict, _vector
from rcdpr.model.mesh_bodies import BODIES_KEY, TREE_KEY, describe_open, mesh_bodies
from rcdpr.model.mesh_file import load_mesh, mesh_from_arrays
from rcdpr.model.pose import Pose

_log = logging.getLogger(__name__)


class _Object(_Strict):
    name: Optional[str] = None
    pose: Pose = Pose()

    def contains(self, points: Any) -> np.ndarray:
        """Whether world-frame points lie strictly inside the solid (the surface is outside).

        Parameters
        ----------
        points : array_like, shape (n, 3)
            Points in the world frame [m].

        Returns
        -------
        ndarray of bool, shape (n,)
        """
        x = np.asarray(points, dtype=float).reshape(-1, 3)
        return self._contains(x)

    def _contains(self, x: np.ndarray) -> np.ndarray:  # pragma: no cover - every type overrides
        raise NotImplementedError


class Sphere(_Object):
    """Sphere of ``radius`` [m] centred at ``center`` (object frame)."""

    type: Literal["sphere"]
    center: Vec3 = [0.0, 0.0, 0.0]
    radius: PositiveFloat

    def _contains(self, x):
        return np.linalg.norm(x - self.pose.apply(self.center), axis=-1) < self.radius


class Capsule(_Object):
    """Capsule (segment ``p0``-``p1`` swept by a ball of ``radius``) [m], object frame."""

    type: Literal["capsule"]
    p0: Vec3
    p1: Vec3
    radius: PositiveFloat

    def _contains(self, x):
        a, b = self.pose.apply(self.p0), self.pose.apply(self.p1)
        d = b - a
        s = np.clip((x - a) @ d / max(float(d @ d), np.finfo(float).tiny), 0.0, 1.0)
        return np.linalg.norm(x - a - s[:, None] * d, axis=-1) < self.radius


class Cylinder(_Object):
    """Finite cylinder with flat ends, axis ``p0``-``p1`` (object frame), ``radius`` [m]."""

    type: Literal["cylinder"]
    p0: Vec3
    p1: Vec3
    radius: PositiveFloat

    @model_validator(mode="after")
    def _length(self):
        if not np.linalg.norm(np.subtract(self.p1, self.p0)) > 0:
            raise ProblemError("p1", "must differ from p0 (a cylinder needs a length)")
        return self

    def _contains(self, x):
        a, b = self.pose.apply(self.p0), self.pose.apply(self.p1)
        height = float(np.linalg.norm(b - a))
        axis = (b - a) / height
        h = (x - a) @ axis
        rho = np.linalg.norm(x - a - h[:, None] * axis, axis=-1)
        return (h > 0.0) & (h < height) & (rho < self.radius)


class Box(_Object):
    """Box of full edge lengths ``size`` [m], centred at the pose position."""

    type: Literal["box"]
    size: _vector(3, PositiveFloat)

    def _contains(self, x):
        local = (x - np.asarray(self.pose.position, float)) @ self.pose.rotation  # R^T (x - c)
        return np.all(np.abs(local) < np.asarray(self.size, float) / 2.0, axis=-1)


def _read_mesh_bytes(path: pathlib.Path) -> bytes:
    """The bytes of a mesh file named without confinement (CLI problems), checked first."""
    if not path.exists():
        raise ProblemError("file", f"mesh file {str(path)!r} does not exist")
    if path.is_dir():
        raise ProblemError("file", f"{str(path)!r} is a directory, not a mesh file")
    if not path.is_file():          # /dev/zero, a FIFO: reading would never end
        raise ProblemError("file", f"{str(path)!r} is not a regular file")
    size = path.stat().st_size
    if size > admission.MAX_MESH_BYTES:
        raise ProblemError("file", f"mesh file {str(path)!r} has {size:,} bytes, more than "
                                   f"the limit of {admission.MAX_MESH_BYTES:,}")
    return path.read_bytes()


class Mesh(_Object):
    """Triangle mesh from ``file`` (relative to the problem file), scaled then posed.

    Loaded at validation time from the bytes read once (``sha256`` is their digest), by
    content and bounded (:func:`rcdpr.model.mesh_file.load_mesh`); with ``data_dirs`` in the
    validation context the file is read confined to them
    (:func:`rcdpr.model.files.read_confined`: no check-then-open race). A mesh given as
    arrays (a ROS request) is made by :meth:`from_arrays` instead: no file, ``file`` None.
    A point is inside the mesh when it is inside one of its closed bodies
    (:mod:`rcdpr.model.mesh_bodies`); open bodies are logged as a warning when the mesh is
    loaded and enclose nothing.
    """

    type: Literal["mesh"]
    file: Optional[str] = None
    scale: Union[PositiveFloat, _vector(3, PositiveFloat)] = 1.0

    _resolved: Optional[pathlib.Path] = PrivateAttr(default=None)
    _sha256: str = PrivateAttr(default="")
    _local: Any = PrivateAttr(default=None)
    _bodies: Any = PrivateAttr(default=None)
    _world: Any = PrivateAttr(default=None)

    @model_validator(mode="after")
    def _load(self, info: ValidationInfo):
        if self._local is not None:          # made by from_arrays (validated again as a field)
            return self
        if self.file is None:
            raise ProblemError("file", "a mesh needs its file (a mesh file: STL, OBJ or PLY)")
        base = (info.context or {}).get("base_dir") if info is not None else None
        roots = (info.context or {}).get("data_dirs") if info is not None else None
        path = pathlib.Path(self.file)
        if not path.is_absolute():
            path = pathlib.Path(base or os.getcwd()) / path
        if roots is None:
            data = _read_mesh_bytes(path)
        else:                             # resolved once: what is checked is what is read
            path = real_path(path)
            data = read_confined(path, roots, "file", admission.MAX_MESH_BYTES)
        mesh = load_mesh(data, str(path))
        if not (_is_number(self.scale) and float(self.scale) == 1.0):
            mesh.apply_scale(self.scale if _is_number(self.scale) else np.asarray(self.scale))
        self._resolved = path.resolve()
        self._attach(mesh, hashlib.sha256(data).hexdigest(), str(path))
        return self

    @classmethod
    def from_arrays(cls, vertices: Any, triangles: Any, *, name: Optional[str] = None,
                    pose: Optional[Pose] = None, field: str = "mesh") -> "Mesh":
        """A mesh of vertex and triangle arrays (object frame), no file.

        Checked and bounded as a mesh file is (:func:`rcdpr.model.mesh_file.mesh_from_arrays`,
        errors naming ``{field}.vertices`` / ``{field}.triangles``); ``sha256`` is the digest of
        the OBJ file of the arrays (:func:`rcdpr.model.mesh_file.obj_sha256`), so the arrays
        and that file give one map key.

        Parameters
        ----------
        vertices : array_like, shape (n, 3)
            Vertex positions [m] in the object frame.
        triangles : array_like of int, shape (k, 3)
            0-based vertex indices.
        name : str, optional
        pose : Pose, optional
            Object frame in the world frame (default identity).
        field : str
            The object's field, for errors and the open-body warning.
        """
        mesh, sha256 = mesh_from_arrays(vertices, triangles, field)
        obj = cls.model_construct(type="mesh", name=name, pose=pose if pose is not None else Pose())
        obj._attach(mesh, sha256, field)
        return obj

    def _attach(self, mesh, sha256: str, shown: str) -> None:
        """Hold the object-frame ``mesh`` (trimesh), its digest and its bodies."""
        self._sha256 = sha256
        self._local = mesh
        self._bodies = mesh_bodies(mesh.faces, len(mesh.vertices))
        warning = describe_open(self._bodies, shown)
        if warning:
            _log.warning("%s", warning)

    @property
    def path(self) -> Optional[pathlib.Path]:
        return self._resolved

    @property
    def sha256(self) -> str:
        return self._sha256

    @property
    def bodies(self):
        """The bodies of the mesh and which are closed (:class:`rcdpr.model.mesh_bodies.Bodies`)."""
        return self._bodies

    def world_mesh(self):
        """The mesh in the world frame (a :class:`trimesh.Trimesh`, made once per pose and
        shared: do not modify it). Its metadata carry the :attr:`bodies`.
        """
        T = np.eye(4)
        T[:3, :3] = self.pose.rotation
        T[:3, 3] = self.pose.position
        if self._world is None or not np.array_equal(self._world[0], T):
            import trimesh

            # trimesh's own transform (Trimesh.apply_transform): the same vertices to the bit
            v = trimesh.transformations.transform_points(self._local.vertices, T)
            mesh = trimesh.Trimesh(vertices=v, faces=self._local.faces, process=False)
            mesh.metadata[BODIES_KEY] = self._bodies
            self._world = (T, mesh)
        return self._world[1]

    def _contains(self, x):
        out = np.zeros(len(x), dtype=bool)
        if not self._bodies.closed.any():
            return out
        mesh = self.world_mesh()
        lo, hi = mesh.bounds
        box = np.flatnonzero(np.all((x > lo) & (x < hi), axis=1))  # the rest is outside: exact
        if box.size:
            out[box] = inside_closed_bodies(x[box], mesh.triangles, self._bodies,
                                            tree=self._tree)
        return out

    def _tree(self):
        """The AABB tree of the world mesh's triangles (built once per pose, on first use)."""
        mesh = self.world_mesh()
        if mesh.metadata.get(TREE_KEY) is None:
            from rcdpr.model._mesh_tree import LEAF_SIZE, build_tree

            mesh.metadata[TREE_KEY] = build_tree(np.ascontiguousarray(mesh.triangles), LEAF_SIZE)
        return mesh.metadata[TREE_KEY]


#: Above this many (point, closed-body triangle) pairs the inside test counts signed ray
#: crossings through an AABB tree instead of summing every triangle's solid angle (~50 ns a
#: pair: 1 s). Below it the winding number decides every point.
RAY_WORK = 20_000_000


def inside_closed_bodies(points: Any, triangles: Any, bodies, parallel: bool = False,
                         tree=None) -> np.ndarray:
    """Whether points are inside a closed body of a mesh (:mod:`rcdpr.model.mesh_bodies`).

    ``|w| > 1/2`` for the generalized winding number ``w`` of one closed body, computed only for
    the bodies whose bounding box holds the point (compiled kernel, no (points x triangles)
    array; ``parallel``: over the points in numba's thread pool, for the map engine).

    Above :data:`RAY_WORK` pairs, with ``tree`` (a callable returning the mesh's AABB tree,
    :func:`rcdpr.model._mesh_tree.build_tree`), ``w`` of each closed body is its signed count of
    crossings with one generic ray (+1 leaving, -1 entering: the winding number of a closed
    surface, exactly, where the ray crosses triangle interiors transversally), O(log t) per
    point; a point whose ray is ambiguous (a crossing within 1e-9 of an edge in barycentric
    terms, in a triangle's plane, or within 1e-9 m of the point) gets the winding number sum.

    Parameters
    ----------
    points : array_like, shape (k, 3)
        Query points [m].
    triangles : array_like, shape (t, 3, 3)
        The mesh's triangle corners [m], same frame, in the order of ``bodies.label``.
    bodies : rcdpr.model.mesh_bodies.Bodies
    parallel : bool
    tree : callable, optional

    Returns
    -------
    ndarray of bool, shape (k,)
    """
    from rcdpr.model import _winding_kernel as kern

    x = np.ascontiguousarray(np.asarray(points, dtype=float).reshape(-1, 3))
    out = np.zeros(len(x), dtype=np.bool_)
    order, start = bodies.closed_order()
    if len(order) == 0 or len(x) == 0:
        return out
    tri = np.ascontiguousarray(np.asarray(triangles, dtype=float).reshape(-1, 3, 3))
    todo = x
    if tree is not None and len(x) * len(order) > RAY_WORK:
        lo, hi, left, _, first, count, perm = tree()
        ambiguous = np.zeros(len(x), dtype=np.bool_)
        (kern.ray_inside_parallel if parallel else kern.ray_inside)(
            x, tri, lo, hi, left, first, count, perm, bodies.label, bodies.closed, out, ambiguous)
        todo = x[ambiguous]
        if len(todo) == 0:
            return out
    # one closed body: all triangles in file order (the plain winding-number sum), no copy
    btri = tri if len(order) == len(tri) and bodies.count == 1 else np.ascontiguousarray(tri[order])
    lo = np.minimum.reduceat(btri.min(axis=1), start[:-1], axis=0)
    hi = np.maximum.reduceat(btri.max(axis=1), start[:-1], axis=0)
    res = np.zeros(len(todo), dtype=np.bool_)
    (kern.inside_bodies_parallel if parallel else kern.inside_bodies)(todo, btri, start, lo, hi, res)
    if todo is x:
        return res
    out[ambiguous] = res
    return out


def winding_number(points: Any, triangles: Any) -> np.ndarray:
    """Generalized winding number of points w.r.t. a closed triangle mesh (Jacobson et al. 2013).

    The sum over the triangles of the signed solid angle they subtend at the point (Van
    Oosterom & Strackee's formula), over ``4 pi``: 1 inside a closed, outward-oriented
    surface, 0 outside (-1 inside an inward-oriented one). Compiled serial kernel
    (:mod:`rcdpr.model._winding_kernel`), no (points x triangles) array.

    Parameters
    ----------
    points : array_like, shape (k, 3)
        Query points [m].
    triangles : array_like, shape (t, 3, 3)
        Triangle corners [m], same frame.

    Returns
    -------
    w : ndarray, shape (k,)
    """
    from rcdpr.model._winding_kernel import winding_numbers

    x = np.ascontiguousarray(np.asarray(points, dtype=float).reshape(-1, 3))
    tri = np.ascontiguousarray(np.asarray(triangles, dtype=float).reshape(-1, 3, 3))
    out = np.empty(len(x))
    winding_numbers(x, tri, out)
    return out


EnvironmentObject = Annotated[Union[Sphere, Capsule, Cylinder, Box, Mesh],
                              Field(discriminator="type")]


def _bounded_objects(v: Any) -> Any:
    if hasattr(v, "__len__"):  # counted before every object is validated
        admission.check_count("", len(v), admission.MAX_OBJECTS, "objects")
    return v


class Environment(_Strict):
    """Obstacles of the workspace (§3.5.3); the accessors return world-frame arrays."""

    objects: Annotated[list[EnvironmentObject], BeforeValidator(_bounded_objects)] = []

    def _of(self, kind):
        return [o for o in self.objects if isinstance(o, kind)]

    def spheres(self) -> tuple[np.ndarray, np.ndarray]:
        """``center (n, 3)`` [m], ``radius (n,)`` [m]."""
        objs = self._of(Sphere)
        c = np.array([o.pose.apply(o.center) for o in objs]).reshape(-1, 3)
        return c, np.array([o.radius for o in objs], dtype=float)

    def _segments(self, kind):
        objs = self._of(kind)
        p0 = np.array([o.pose.apply(o.p0) for o in objs]).reshape(-1, 3)
        p1 = np.array([o.pose.apply(o.p1) for o in objs]).reshape(-1, 3)
        return p0, p1, np.array([o.radius for o in objs], dtype=float)

    def capsules(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``p0 (n, 3)``, ``p1 (n, 3)`` segment end points [m], ``radius (n,)`` [m]."""
        return self._segments(Capsule)

    def cylinders(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``p0 (n, 3)``, ``p1 (n, 3)`` centres of the flat ends [m], ``radius (n,)`` [m]."""
        return self._segments(Cylinder)

    def boxes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``center (n, 3)`` [m], ``rotation (n, 3, 3)`` (box to world), ``half_extents (n, 3)``."""
        objs = self._of(Box)
        c = np.array([o.pose.position for o in objs], dtype=float).reshape(-1, 3)
        R = np.array([o.pose.rotation for o in objs], dtype=float).reshape(-1, 3, 3)
        h = np.array([o.size for o in objs], dtype=float).reshape(-1, 3) / 2.0
        return c, R, h

    def meshes(self) -> list:
        """Triangle meshes (:class:`trimesh.Trimesh`) already transformed to the world frame."""
        return [o.world_mesh() for o in self._of(Mesh)]

    def indices(self, kind: str) -> list[int]:
        """Indices into ``objects`` of the objects of one type, in the order of its accessor.

        ``kind`` is ``"sphere"``, ``"capsule"``, ``"cylinder"``, ``"box"`` or ``"mesh"``;
        e.g. row ``k`` of :meth:`capsules` is ``objects[indices("capsule")[k]]``.
        """
        return [k for k, o in enumerate(self.objects) if o.type == kind]

    def label(self, k: int) -> str:
        """``environment.objects[k]`` with its type and name, for messages."""
        o = self.objects[k]
        return f"environment.objects[{k}] ({o.type}{f' {o.name!r}' if o.name else ''})"

    def first_inside(self, points: Any) -> np.ndarray:
        """Index of the first object strictly containing each point (-1: in none).

        Parameters
        ----------
        points : array_like, shape (n, 3)
            World-frame points [m], e.g. platform reference points of the path.

        Returns
        -------
        ndarray of int, shape (n,)
        """
        x = np.asarray(points, dtype=float).reshape(-1, 3)
        out = np.full(len(x), -1, dtype=np.int64)
        for k, o in enumerate(self.objects):
            free = out < 0
            if not free.any():
                break
            hit = np.flatnonzero(free)[o.contains(x[free])]
            out[hit] = k
        return out
