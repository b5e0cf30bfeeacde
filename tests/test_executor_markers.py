"""The executor's RViz messages carry every obstacle type and its label.

Builds the ``visualization_msgs`` messages of ``rcdpr_planner.executor_markers`` for the
every-obstacle cell without spinning a node (a stand-in clock); skipped without ROS.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

Marker = pytest.importorskip("visualization_msgs.msg").Marker
Time = pytest.importorskip("builtin_interfaces.msg").Time
executor_markers = pytest.importorskip("rcdpr_planner.executor_markers")

from pictureutil import KINDS, every_obstacle_cell  # noqa: E402


class _Node:
    def get_clock(self):
        return SimpleNamespace(now=lambda: SimpleNamespace(to_msg=Time))


def test_structure_messages_have_every_type_and_label(tmp_path):
    cell = every_obstacle_cell(tmp_path)
    mk = executor_markers.ExecutorMarkers(_Node(), cell, "base")
    shapes = {m.id: m for m in mk.structure if m.ns == "structure"}
    labels = {m.id: m for m in mk.structure if m.ns == "obstacle_labels"}
    kinds = [o.type for o in cell.environment.objects]
    assert sorted(shapes) == sorted(labels) == list(range(len(kinds)))
    expected = {"capsule": Marker.CYLINDER, "cylinder": Marker.CYLINDER,
                "sphere": Marker.SPHERE, "box": Marker.CUBE, "mesh": Marker.TRIANGLE_LIST}
    assert [shapes[i].type for i in range(len(kinds))] == [expected[k] for k in kinds]
    assert {labels[i].text for i in labels} == set(KINDS.values())
    caps = [m for m in mk.structure if m.ns == "structure_caps"]
    assert len(caps) == 2 * kinds.count("capsule") and all(m.type == Marker.SPHERE for m in caps)
    assert all(m.type == Marker.TEXT_VIEW_FACING for m in labels.values())
    (mesh_world,) = cell.environment.meshes()
    mesh = shapes[kinds.index("mesh")]
    pts = np.array([[p.x, p.y, p.z] for p in mesh.points])
    assert len(pts) == 3 * len(mesh_world.faces)
    assert np.allclose(pts.min(axis=0), mesh_world.bounds[0]) and \
        np.allclose(pts.max(axis=0), mesh_world.bounds[1])
    assert all(m.header.frame_id == "base" for m in mk.structure)
    # the per-step array keeps the structure and adds the moving parts
    P = cell.discretized_path().positions
    arr = mk.array(P, cell.configurations().exit_points(0), 0, P[0], np.eye(3), 0)
    assert {m.ns for m in arr.markers} == {"structure", "structure_caps", "obstacle_labels", "path",
                                           "exit_points", "cables", "platform", "configuration"}
