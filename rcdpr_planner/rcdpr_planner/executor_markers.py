# Copyright 2026 rcdpr developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.
"""RViz markers of the executor (``rcdpr/markers``): obstacles with labels, path, exit points,
cables, platform and a text with the step and configuration. Moved out of the executor node.

What the obstacle markers contain (every type: capsule, cylinder, sphere, box, mesh, and the
labels) is decided by the core, :func:`rcdpr.plots.markers.obstacle_markers`; this module only
builds the messages.
"""

from __future__ import annotations

from geometry_msgs.msg import Point
import numpy as np
from rcdpr.plots.markers import obstacle_markers
from rcdpr.plots.scene import scene_obstacles
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray


def point(p) -> Point:
    return Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))


class ExecutorMarkers:
    """Builds the marker arrays of a node for a problem in frame ``frame_id``."""

    def __init__(self, node, problem, frame_id: str):
        self.node, self.problem, self.frame_id = node, problem, frame_id
        self.m = int(problem.robot.n_cables)
        self.structure = self._structure_markers()

    def _marker(self, ns: str, mid: int, mtype: int, rgba, scale) -> Marker:
        mk = Marker()
        mk.header.frame_id = self.frame_id
        mk.header.stamp = self.node.get_clock().now().to_msg()
        mk.ns, mk.id, mk.type, mk.action = ns, mid, mtype, Marker.ADD
        mk.pose.orientation.w = 1.0
        mk.scale.x, mk.scale.y, mk.scale.z = (float(s) for s in scale)
        mk.color = ColorRGBA(r=float(rgba[0]), g=float(rgba[1]), b=float(rgba[2]),
                             a=float(rgba[3]))
        return mk

    def _structure_markers(self) -> list:
        """Every environment object and its label (:func:`rcdpr.plots.markers.obstacle_markers`)."""
        out = []
        for spec in obstacle_markers(scene_obstacles(self.problem.environment)):
            mk = self._marker(spec.ns, spec.id, getattr(Marker, spec.type), spec.color,
                              spec.scale)
            mk.pose.position = point(spec.position)
            o = mk.pose.orientation
            o.x, o.y, o.z, o.w = spec.orientation
            mk.points = [point(p) for p in spec.points]
            mk.text = spec.text
            out.append(mk)
        return out

    def array(self, path_positions, exit_points, k: int, position, rotation,
              config_index: int) -> MarkerArray:
        """Markers for step ``k`` with the platform at ``position`` / ``rotation``."""
        ep = exit_points                                                  # (m, 3)
        b = position[:, None] + rotation @ np.asarray(self.problem.robot.anchors).T  # (3, m)
        path = self._marker('path', 0, Marker.LINE_STRIP, (0.2, 0.4, 1.0, 1.0), (0.01, 0, 0))
        path.points = [point(p) for p in path_positions]
        exits = self._marker('exit_points', 0, Marker.SPHERE_LIST, (1.0, 0.2, 0.2, 1.0),
                             (0.08, 0.08, 0.08))
        exits.points = [point(p) for p in ep]
        cables = self._marker('cables', 0, Marker.LINE_LIST, (0.1, 0.1, 0.1, 1.0), (0.01, 0, 0))
        cables.points = [q for i in range(self.m) for q in (point(ep[i]), point(b[:, i]))]
        plat = self._marker('platform', 0, Marker.LINE_STRIP, (0.0, 0.6, 0.0, 1.0),
                            (0.02, 0, 0))
        plat.points = [point(b[:, i]) for i in list(range(self.m)) + [0]]
        text = self._marker('configuration', 0, Marker.TEXT_VIEW_FACING, (1, 1, 1, 1),
                            (0, 0, 0.2))
        text.pose.position = point(np.asarray(ep).max(axis=0) + [0.0, 0.0, 0.3])
        text.text = f'step {k}: configuration {config_index}'
        return MarkerArray(markers=self.structure + [path, exits, cables, plat, text])
