"""Benchmark: a ROS request with a mesh, as arrays vs through an OBJ file.

A ``shape_msgs/Mesh`` in a planning request reaches the core as vertex and triangle arrays
(:func:`rcdpr.app.requests.build_problem`, :meth:`rcdpr.model.Mesh.from_arrays`: checked and
bounded as a mesh file is, named by the SHA-256 of its OBJ text). The earlier implementation
wrote every mesh of a request to a temporary OBJ file (``repr`` floats) and parsed the
problem's YAML form, which read the file back with trimesh. Both are timed here on the small
request of ``tests/test_requests.py`` with a closed icosphere of 0.2 m radius as its one
obstacle (``--subdivisions``: 4**s * 20 triangles), in interleaved rounds:

* ``arrays``: ``build_problem`` of the request (what the nodes do now);
* ``OBJ file``: the OBJ text written to a temporary directory, then ``parse_problem`` of the
  YAML form naming it (what they did).

Both give the same mesh (vertices and faces) and the same map key; this is checked each
round. Prints markdown: best and median wall time [s] per size, and the load average.

    PYTHONPATH=src python bench/bench_requests.py [--subdivisions 6 7 8] [--rounds 3]
"""

from __future__ import annotations

import argparse
import os
import pathlib
import statistics
import sys
import tempfile
import time

import numpy as np

ROBOT = "tubular-inner"


def request_of(vertices, faces) -> dict:
    """The request of ``tests/test_requests.small_request`` with the mesh as its obstacle."""
    return {"via_points": [[0.0, -1.0, 1.0], [0.0, 1.0, 1.0], [0.5, 1.0, 1.5]],
            "segments": [[0, 1], [1, 2]], "n_points": 20,
            "process_wrench_min": [-30, -30, 0, 0, 0, 0],
            "process_wrench_max": [30, 30, 0, 0, 0, 0],
            "environment": [{"kind": "mesh", "vertices": vertices, "triangles": faces,
                             "position": [1.0, 1.5, 1.0]}]}


def via_obj_file(request: dict, robot: dict, directory: pathlib.Path):
    """The problem of ``request`` as the earlier implementation built it: its mesh written as
    an OBJ file, the problem's YAML form parsed (the file read back)."""
    from rcdpr.app.requests import path_section, task_section
    from rcdpr.model import parse_problem
    from rcdpr.model.mesh_file import obj_text_chunks

    mesh = request["environment"][0]
    (directory / "mesh0.obj").write_bytes(b"".join(obj_text_chunks(mesh["vertices"],
                                                                   mesh["triangles"])))
    data = {"name": "ros-request", "robot": robot["robot"], "layout": robot["layout"],
            "task": task_section(request, robot["task"]), "path": path_section(request),
            "environment": {"objects": [{"type": "mesh", "file": "mesh0.obj",
                                         "pose": {"position": mesh["position"]}}]}}
    return parse_problem(data, base_dir=directory)


def main(argv=None) -> int:
    import trimesh

    from rcdpr.app.requests import build_problem, load_robot_description
    from rcdpr.mapping.key import map_key

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subdivisions", type=int, nargs="+", default=[6, 7, 8])
    ap.add_argument("--rounds", type=int, default=3)
    a = ap.parse_args(argv)
    robot = load_robot_description(ROBOT)
    load0 = os.getloadavg()[0]
    rows = []
    for s in a.subdivisions:
        ico = trimesh.creation.icosphere(subdivisions=s, radius=0.2)
        req = request_of(np.asarray(ico.vertices, float), np.asarray(ico.faces, np.int64))
        times = {"arrays": [], "OBJ file": []}
        for _ in range(a.rounds):
            t0 = time.perf_counter()
            new = build_problem(req, robot)
            times["arrays"].append(time.perf_counter() - t0)
            with tempfile.TemporaryDirectory(prefix="rcdpr-bench-requests-") as tmp:
                t0 = time.perf_counter()
                old = via_obj_file(req, robot, pathlib.Path(tmp))
                times["OBJ file"].append(time.perf_counter() - t0)
            (m_new,), (m_old,) = new.environment.meshes(), old.environment.meshes()
            if not (np.array_equal(m_new.vertices, m_old.vertices)
                    and np.array_equal(m_new.faces, m_old.faces)
                    and map_key(new, new.discretized_path()) == map_key(old, old.discretized_path())):
                print(f"MISMATCH at subdivisions {s}", file=sys.stderr)
                return 1
        rows.append((len(ico.faces), times))
    print(f"Request with one mesh obstacle (icosphere), {a.rounds} interleaved rounds, "
          f"load average {load0:.1f} -> {os.getloadavg()[0]:.1f}; same mesh and map key "
          "both ways (checked every round).\n")
    print("| triangles | arrays best / median [s] | OBJ file best / median [s] | median ratio |")
    print("|---:|---:|---:|---:|")
    for n, t in rows:
        new, old = t["arrays"], t["OBJ file"]
        print(f"| {n:,} | {min(new):.2f} / {statistics.median(new):.2f} | "
              f"{min(old):.2f} / {statistics.median(old):.2f} | "
              f"{statistics.median(old) / statistics.median(new):.1f}x |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
