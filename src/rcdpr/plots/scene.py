"""What every picture of a problem shows, independent of the drawing library.

One definition of the scene, shared by the matplotlib views (:mod:`rcdpr.plots.draw`: render,
path, map and plan PNGs) and by the RViz markers of the executor
(``rcdpr_planner/executor_markers.py``):

* :func:`scene_obstacles` -- every environment object (capsule, cylinder, sphere, box, mesh) as
  one :class:`Obstacle` with its label (the object's ``name``, else ``"<type> <index>"``), its
  colour (one per type, :data:`OBSTACLE_COLORS`), its primitive parameters and a surface
  triangulation (trimesh's primitive constructors; a mesh is its own triangles). A 2-D view
  fills the projected triangles, which is the exact silhouette of the object; a 3-D view draws
  the triangles.
* :func:`cable_states` -- the cables of a configuration at a platform pose, each with the
  bitmask of the constraints it violates (:data:`rcdpr.constraints.evaluate.CONSTRAINT_BITS`),
  coloured by :func:`cable_color` (:data:`CONSTRAINT_COLORS`).

No matplotlib and no ROS here: numpy and trimesh only, so that the executor node can use it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from rcdpr.errors import ProblemError

__all__ = ["Obstacle", "scene_obstacles", "OBSTACLE_COLORS", "OBSTACLE_KINDS",
           "CONSTRAINT_COLORS", "CONSTRAINT_LABELS", "CABLE_OK_COLOR", "CableStates",
           "cable_states", "cable_color", "hex_to_rgb", "MAX_MESH_FACES"]

#: Obstacle types in the order of :class:`rcdpr.model.environment.Environment` accessors.
OBSTACLE_KINDS = ("capsule", "cylinder", "sphere", "box", "mesh")

#: One colour per obstacle type (hex). Chosen apart from the other elements of the pictures
#: (exit-point grid light blue, path navy, via points green, cable colours below).
OBSTACLE_COLORS = {
    "capsule": "#c9a227",   # gold: the tubes of the bundled structure
    "cylinder": "#6b8e23",  # olive
    "sphere": "#8e6bbf",    # lavender
    "box": "#8c510a",       # brown
    "mesh": "#2a9d8f",      # teal: a user's STL machine
}

#: Colour of a cable for each violated constraint (hex); cables violating none are
#: :data:`CABLE_OK_COLOR`.
CONSTRAINT_COLORS = {
    "environment_collision": "#e31a1c",   # red
    "cable_interference": "#ff7f00",      # orange
    "wrench_feasibility": "#e7298a",      # magenta
    "pose_error": "#00a6d6",              # cyan
}
CABLE_OK_COLOR = "#222222"

#: Legend text of each constraint (paper §3.5).
CONSTRAINT_LABELS = {
    "environment_collision": "cable hits an obstacle (§3.5.3)",
    "cable_interference": "cable-cable interference (eq. 7)",
    "wrench_feasibility": "capacity margin <= 0 (eq. 6, whole pose)",
    "pose_error": "pose error above threshold (eqs. 8-9, whole pose)",
}

#: A drawn mesh keeps at most this many triangles (every k-th face); matplotlib's 3-D drawing
#: slows down beyond, and the silhouette of a machine stays recognisable.
MAX_MESH_FACES = 4000

_SECTIONS = 24  # facets around a capsule / cylinder


def hex_to_rgb(color: str) -> tuple[float, float, float]:
    """``"#rrggbb"`` -> (r, g, b) in [0, 1]."""
    c = color.lstrip("#")
    return tuple(int(c[k:k + 2], 16) / 255.0 for k in (0, 2, 4))


@dataclass
class Obstacle:
    """One environment object as the pictures draw it (world frame, metres).

    Attributes
    ----------
    kind : one of :data:`OBSTACLE_KINDS`
    index : int
        Position in ``environment.objects``.
    label : str
        The object's ``name``, else ``"<kind> <index>"``.
    color : str
        Hex colour of the type (:data:`OBSTACLE_COLORS`).
    params : dict
        Primitive parameters: capsule / cylinder ``p0, p1 (3,), radius``; sphere ``center,
        radius``; box ``center (3,), rotation (3, 3), half_extents (3,)``; mesh ``n_faces``.
    triangles : ndarray, shape (n, 3, 3)
        Surface triangulation (a mesh: at most :data:`MAX_MESH_FACES` of its faces).
    """

    kind: str
    index: int
    label: str
    color: str
    params: dict
    triangles: np.ndarray = field(repr=False)

    @property
    def anchor(self) -> np.ndarray:
        """Where the label goes: the top centre of the bounding box (3,) [m]."""
        pts = self.triangles.reshape(-1, 3)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        return np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, hi[2]])

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        pts = self.triangles.reshape(-1, 3)
        return pts.min(axis=0), pts.max(axis=0)


def _aligned(mesh, p0, p1):
    """A z-axis-centred trimesh primitive moved onto the segment p0-p1."""
    import trimesh

    d = np.asarray(p1, float) - np.asarray(p0, float)
    T = trimesh.geometry.align_vectors([0.0, 0.0, 1.0], d / np.linalg.norm(d))
    T[:3, 3] = (np.asarray(p0, float) + np.asarray(p1, float)) / 2
    mesh.apply_transform(T)
    return mesh


def _capsule(p0, p1, r):
    import trimesh

    h = float(np.linalg.norm(np.subtract(p1, p0)))
    if h < 1e-12:                         # a capsule of zero length is a sphere
        return _sphere(p0, r)
    return _aligned(trimesh.creation.capsule(height=h, radius=r, count=[_SECTIONS, 8]), p0, p1)


def _cylinder(p0, p1, r):
    import trimesh

    return trimesh.creation.cylinder(radius=r, segment=np.stack([p0, p1]), sections=_SECTIONS)


def _sphere(c, r):
    import trimesh

    return trimesh.creation.icosphere(subdivisions=2, radius=r).apply_translation(c)


def _box(c, R, h):
    import trimesh

    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, c
    return trimesh.creation.box(extents=2 * np.asarray(h), transform=T)


def _label(obj, kind: str, index: int) -> str:
    return obj.name if obj.name else f"{kind} {index}"


def scene_obstacles(environment) -> list[Obstacle]:
    """Every object of ``environment`` (:class:`rcdpr.model.Environment`) as an :class:`Obstacle`.

    The order is the order of ``environment.objects``; geometry comes from the environment's
    world-frame accessors (the same arrays the collision checks of §3.5.3 use).
    """
    from rcdpr.model.environment import Box, Capsule, Cylinder, Mesh, Sphere

    kinds = {Capsule: "capsule", Cylinder: "cylinder", Sphere: "sphere", Box: "box", Mesh: "mesh"}
    arrays = {"capsule": list(zip(*environment.capsules())),
              "cylinder": list(zip(*environment.cylinders())),
              "sphere": list(zip(*environment.spheres())),
              "box": list(zip(*environment.boxes())),
              "mesh": environment.meshes()}
    seen = dict.fromkeys(OBSTACLE_KINDS, 0)
    out = []
    for index, obj in enumerate(environment.objects):
        kind = kinds[type(obj)]
        geo = arrays[kind][seen[kind]]
        seen[kind] += 1
        if kind in ("capsule", "cylinder"):
            p0, p1, r = geo
            params = {"p0": p0, "p1": p1, "radius": float(r)}
            tri = (_capsule if kind == "capsule" else _cylinder)(p0, p1, r).triangles
        elif kind == "sphere":
            c, r = geo
            params = {"center": c, "radius": float(r)}
            tri = _sphere(c, r).triangles
        elif kind == "box":
            c, R, h = geo
            params = {"center": c, "rotation": R, "half_extents": h}
            tri = _box(c, R, h).triangles
        else:
            faces = geo.faces[:: max(1, -(-len(geo.faces) // MAX_MESH_FACES))]
            params = {"n_faces": int(len(geo.faces))}
            tri = geo.vertices[faces]
        out.append(Obstacle(kind, index, _label(obj, kind, index), OBSTACLE_COLORS[kind], params,
                            np.asarray(tri, dtype=float)))
    return out


@dataclass
class CableStates:
    """Cables of one configuration at one platform pose and what each violates.

    Attributes
    ----------
    exit_points, platform_points : ndarray, shape (m, 3)
        ``A_i`` and ``B_i = t + R b_i`` [m].
    bits : ndarray of uint8, shape (m,)
        Per cable, the :data:`CONSTRAINT_BITS` it violates: ``environment_collision`` if its own
        distance to the environment is below ``phi_c / 2``, ``cable_interference`` if it is one
        of a pair closer than ``phi_c``; the whole-pose constraints (wrench feasibility, pose
        error) set their bit on every cable.
    pose_failed : int
        Bitmask of :func:`rcdpr.constraints.evaluate.evaluate_poses` for the pose (the union
        of ``bits`` equals it; tested).
    environment_distance : ndarray, shape (m,)
        Per-cable distance to the environment [m] (inf without obstacles).
    """

    exit_points: np.ndarray
    platform_points: np.ndarray
    bits: np.ndarray
    pose_failed: int
    environment_distance: np.ndarray

    @property
    def colors(self) -> list[str]:
        return [cable_color(b) for b in self.bits]


def cable_color(bits: int) -> str:
    """Colour of a cable: the first violated constraint in the order of
    :data:`CONSTRAINT_COLORS` (per-cable ones before whole-pose ones), else :data:`CABLE_OK_COLOR`.
    """
    from rcdpr.constraints.evaluate import CONSTRAINT_BITS

    for name, color in CONSTRAINT_COLORS.items():
        if int(bits) & CONSTRAINT_BITS[name]:
            return color
    return CABLE_OK_COLOR


def cable_states(problem, config: int, position, rotation: Optional[np.ndarray] = None
                 ) -> CableStates:
    """Evaluate configuration ``config`` at the platform pose and attribute the violations.

    Parameters
    ----------
    problem : rcdpr.model.Problem
    config : int
        Configuration index.
    position : array_like, shape (3,)
        Platform position ``t`` [m].
    rotation : array_like, shape (3, 3), optional
        Platform orientation (default the task's).

    The pose-level result is :func:`rcdpr.constraints.evaluate.evaluate_poses` (the one source
    of truth); only the split of the two per-cable constraints over the cables is computed here,
    with the same distance functions (:mod:`rcdpr.constraints.collision`).
    """
    from rcdpr.constraints import collision
    from rcdpr.constraints.evaluate import CONSTRAINT_BITS, evaluate_poses

    t = np.asarray(position, dtype=float)
    if t.shape != (3,) or not np.all(np.isfinite(t)):
        raise ProblemError("position", f"expected 3 finite numbers, got {np.ravel(t).tolist()}")
    R = np.asarray(problem.task.rotation if rotation is None else rotation, dtype=float)
    ev = evaluate_poses(problem, [int(config)], t[None], R[None])
    a = np.asarray(problem.configurations().exit_points(int(config)), dtype=float)
    b = t + np.asarray(problem.robot.anchors, dtype=float) @ R.T
    phi = float(problem.robot.cable_diameter)
    d_env = np.asarray(collision.environment_min_distance(a, b, problem.environment), float)
    d_cc = collision.cable_cable_distances(a, b)
    pose_failed = int(ev.failed[0])
    bits = np.zeros(len(a), dtype=np.uint8)
    env_bit, cc_bit = CONSTRAINT_BITS["environment_collision"], CONSTRAINT_BITS["cable_interference"]
    if pose_failed & env_bit:
        bits[collision.environment_collision(d_env, phi)] |= env_bit
    if pose_failed & cc_bit:
        bits[collision.cable_interference(d_cc, phi).any(axis=1)] |= cc_bit
    bits |= np.uint8(pose_failed & (CONSTRAINT_BITS["wrench_feasibility"]
                                    | CONSTRAINT_BITS["pose_error"]))
    return CableStates(a, b, bits, pose_failed, d_env)
