"""RViz marker contents of the obstacles, without ROS (the executor turns them into messages).

:func:`obstacle_markers` describes every obstacle of :func:`rcdpr.plots.scene.scene_obstacles`
as one marker of namespace ``structure`` (id = index in ``environment.objects``): a sphere as
``SPHERE``, a box as ``CUBE``, a cylinder as ``CYLINDER`` (their exact shapes), a capsule as a
``CYLINDER`` plus its two round ends as ``SPHERE`` markers in namespace ``structure_caps`` (ids
``2 i``, ``2 i + 1``; RViz has no capsule, and primitives keep the array small, which is sent at
every step), a mesh as ``TRIANGLE_LIST`` of its triangles (a mesh file need not be reachable as
a ``package://`` resource, so its triangles are sent instead of a ``MESH_RESOURCE``), and one
``TEXT_VIEW_FACING`` label per obstacle (namespace ``obstacle_labels``, the object's name or
``"<type> <index>"``), all in the colour of the type.
``rcdpr_planner/executor_markers.py`` builds the ``visualization_msgs/Marker`` messages from
these.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rcdpr.plots.scene import Obstacle, hex_to_rgb

__all__ = ["MarkerSpec", "obstacle_markers", "quat_from_z", "quat_from_matrix"]

_LABEL_HEIGHT = 0.12  # text height [m]


@dataclass
class MarkerSpec:
    """One RViz marker (field names as in ``visualization_msgs/Marker``; SI units, world frame).

    ``type`` is the Marker constant's name (``"SPHERE"``, ``"CUBE"``, ``"CYLINDER"``,
    ``"TRIANGLE_LIST"``, ``"TEXT_VIEW_FACING"``); ``orientation`` is (x, y, z, w); ``points``
    (n, 3) only for ``TRIANGLE_LIST`` (three per triangle); ``color`` is (r, g, b, a) in [0, 1].
    """

    ns: str
    id: int
    type: str
    position: np.ndarray
    orientation: tuple
    scale: tuple
    color: tuple
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    text: str = ""


def quat_from_z(d) -> tuple:
    """Quaternion (x, y, z, w) rotating +z onto the direction ``d``."""
    d = np.asarray(d, float)
    d = d / max(np.linalg.norm(d), 1e-12)
    c = float(d[2])
    if c < -1 + 1e-9:
        return (1.0, 0.0, 0.0, 0.0)
    q = np.array([-d[1], d[0], 0.0, 1.0 + c])     # (z x d, 1 + z.d), normalized
    q /= np.linalg.norm(q)
    return tuple(float(v) for v in q)


def quat_from_matrix(R) -> tuple:
    """Quaternion (x, y, z, w) of a rotation matrix (:func:`rcdpr.rotations.matrix_to_quaternion`)."""
    from rcdpr.rotations import matrix_to_quaternion

    return tuple(float(v) for v in matrix_to_quaternion(R))


def obstacle_markers(obstacles: list[Obstacle], alpha: float = 0.85) -> list[MarkerSpec]:
    """Shape markers (namespace ``structure``), capsule end caps (``structure_caps``), then
    label markers (``obstacle_labels``).
    """
    shapes, caps, labels = [], [], []
    ident = (0.0, 0.0, 0.0, 1.0)
    for ob in obstacles:
        rgba = hex_to_rgb(ob.color) + (alpha,)
        p = ob.params
        if ob.kind == "sphere":
            mk = MarkerSpec("structure", ob.index, "SPHERE", np.asarray(p["center"], float),
                            ident, (2 * p["radius"],) * 3, rgba)
        elif ob.kind == "box":
            mk = MarkerSpec("structure", ob.index, "CUBE", np.asarray(p["center"], float),
                            quat_from_matrix(p["rotation"]),
                            tuple(float(v) for v in 2 * np.asarray(p["half_extents"])), rgba)
        elif ob.kind in ("cylinder", "capsule"):
            a, b = np.asarray(p["p0"], float), np.asarray(p["p1"], float)
            mk = MarkerSpec("structure", ob.index, "CYLINDER", (a + b) / 2, quat_from_z(b - a),
                            (2 * p["radius"], 2 * p["radius"], float(np.linalg.norm(b - a))), rgba)
            if ob.kind == "capsule":                       # the round ends
                caps.extend(MarkerSpec("structure_caps", 2 * ob.index + k, "SPHERE", end, ident,
                                       (2 * p["radius"],) * 3, rgba) for k, end in enumerate((a, b)))
        else:                                              # mesh: its triangles
            mk = MarkerSpec("structure", ob.index, "TRIANGLE_LIST", np.zeros(3), ident,
                            (1.0, 1.0, 1.0), rgba, points=ob.triangles.reshape(-1, 3))
        shapes.append(mk)
        labels.append(MarkerSpec("obstacle_labels", ob.index, "TEXT_VIEW_FACING",
                                 ob.anchor + [0.0, 0.0, _LABEL_HEIGHT], ident,
                                 (0.0, 0.0, _LABEL_HEIGHT), (1.0, 1.0, 1.0, 1.0), text=ob.label))
    return shapes + caps + labels
