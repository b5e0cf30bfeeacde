"""Write ``machine.stl``: the L-shaped machine of the 12-cable cell (a closed prism).

Run from anywhere: ``python examples/cells/cell12/make_machine_stl.py``. The STL is committed;
this script documents how it was made: an L-shaped side profile in the x-z plane (a 1.6 m long,
0.7 m high bed and a 0.5 m wide, 1.2 m high column at one end, like a machine tool) extruded
1.0 m along y, in the mesh's own frame (profile corner at the origin, z up); the YAML poses it
in the cell.
"""

from __future__ import annotations

import os

import numpy as np
import trimesh

#: L side profile (x, z) [m], counter-clockwise seen from -y: bed, then column.
PROFILE = [(0.0, 0.0), (1.6, 0.0), (1.6, 0.7), (0.5, 0.7), (0.5, 1.2), (0.0, 1.2)]
DEPTH = 1.0  # extrusion along y [m]


def machine_mesh() -> trimesh.Trimesh:
    n = len(PROFILE)
    xz = np.asarray(PROFILE, float)
    front = np.column_stack([xz[:, 0], np.zeros(n), xz[:, 1]])   # y = 0
    back = np.column_stack([xz[:, 0], np.full(n, DEPTH), xz[:, 1]])
    vertices = np.vstack([front, back])
    # profile fan from the re-entrant corner 3 (it sees every other vertex: the L is star-shaped
    # from there); fix_normals orients every face outwards
    fan = [(3, 4, 5), (3, 5, 0), (3, 0, 1), (3, 1, 2)]
    faces = fan + [(a + n, b + n, c + n) for a, b, c in fan]
    for i in range(n):
        j = (i + 1) % n
        faces += [(i, j, j + n), (i, j + n, i + n)]
    mesh = trimesh.Trimesh(vertices, np.asarray(faces), process=True)
    mesh.fix_normals()
    assert mesh.is_watertight and mesh.is_volume, "the L prism must be a closed solid"
    return mesh


if __name__ == "__main__":
    out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "machine.stl")
    machine_mesh().export(out)
    print(f"wrote {out}")
