"""A user's own 12-cable cell, written into a directory as a user would keep it (YAML + STL).

Not a bundled case and not the paper's robot: a 4 x 3 x 3 m cell, a 0.4 x 0.4 x 0.3 m platform
held by 12 cables (its 8 corners and 4 mid-height points of its sides), exit points on the
upper and lower corners of the cell and the middle of its four walls; a machine drawn as an STL
box on the floor and a short closed path above it. Small on purpose (4 configurations, 16 path
points): a map of it takes seconds, so ROS tests can plan and execute it end to end.
"""

from __future__ import annotations

from pathlib import Path

CELL12 = """\
name: own-cell12
description: a user's 12-cable cell (tests/cellutil.py), not a bundled case

robot:
  anchors:                       # platform frame [m]: 8 corners, then the middles of 4 sides
    - [-0.2, -0.2,  0.15]
    - [ 0.2, -0.2,  0.15]
    - [ 0.2,  0.2,  0.15]
    - [-0.2,  0.2,  0.15]
    - [-0.2, -0.2, -0.15]
    - [ 0.2, -0.2, -0.15]
    - [ 0.2,  0.2, -0.15]
    - [-0.2,  0.2, -0.15]
    - [ 0.0, -0.2,  0.0]
    - [ 0.2,  0.0,  0.0]
    - [ 0.0,  0.2,  0.0]
    - [-0.2,  0.0,  0.0]
  cable_diameter: 0.004
  young_modulus: 1.0e+11
  stiffness_model: EA_over_length
  tension_min: 10.0
  structural_tension_max: 20000.0
  tension_safety_factor: 4.0
  motor: {torque: 10.0, nominal_speed_rpm: 3000, gearbox_ratio: 10, winch_diameter: 0.1}

layout:
  constants: {L: 4.0, W: 3.0, H: 3.0}
  base: {min: [-L/2, -W/2, 0], max: [L/2, W/2, H]}
  parameters:
    zh: [2.6, 3.0]               # height of the upper exit points
    zl: [0.2, 0.5]               # height of the lower exit points
  exit_points:
    - [-L/2, -W/2, zh]
    - [ L/2, -W/2, zh]
    - [ L/2,  W/2, zh]
    - [-L/2,  W/2, zh]
    - [-L/2, -W/2, zl]
    - [ L/2, -W/2, zl]
    - [ L/2,  W/2, zl]
    - [-L/2,  W/2, zl]
    - [ 0.0, -W/2, 1.5]
    - [ L/2,  0.0, 1.5]
    - [ 0.0,  W/2, 1.5]
    - [-L/2,  0.0, 1.5]

task:
  mass: 20.0
  process_wrench_min: [-10, -10, -10, 0, 0, 0]
  process_wrench_max: [10, 10, 0, 0, 0, 0]
  orientation: {rpy: [0, 0, 0]}
  position_error_max: 0.01
  orientation_error_max: 0.05

environment:
  objects:
    - {type: mesh, name: machine, file: machine.stl, pose: {position: [1.2, 0.9, 0.3]}}

path:
  via_points:
    A: [-0.3, -0.3, 1.4]
    B: [ 0.3, -0.3, 1.4]
    C: [ 0.3,  0.3, 1.6]
    D: [-0.3,  0.3, 1.6]
  segments: [[A, B], [B, C], [C, D], [D, A]]
  n_points: 16
"""


#: a gantry beam drawn as an STL plate over the whole path, 0.4 m below the upper exit points:
#: every upper cable of every configuration crosses it at every path point (no plan)
GANTRY = """\
    - {type: mesh, name: gantry, file: gantry.stl, pose: {position: [0.0, 0.0, 2.1]}}
"""


def write_cell12(directory, *, blocked: bool = False) -> Path:
    """Write ``own-cell12.yaml`` and its ``machine.stl`` into ``directory``; the YAML's path.

    ``blocked``: with the gantry of :data:`GANTRY` (``gantry.stl``), which leaves no plan.
    """
    import trimesh

    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    trimesh.creation.box(extents=(0.6, 0.6, 0.6)).export(d / "machine.stl")
    text = CELL12
    if blocked:
        trimesh.creation.box(extents=(3.0, 2.4, 0.05)).export(d / "gantry.stl")
        anchor = "    - {type: mesh, name: machine"
        line = next(ln for ln in text.splitlines() if ln.startswith(anchor))
        text = text.replace(line, line + "\n" + GANTRY.rstrip("\n"))
    (d / "own-cell12.yaml").write_text(text)
    return d / "own-cell12.yaml"


#: The shared 12-cable example cell (examples/cells/cell12) and the settings that make it small
#: enough for a ROS test: 4 of its 540 configurations (one of them covers the short path) and
#: the two segments C-E-B of its path with 20 points. Robot, obstacles (the L-shaped STL
#: machine and the cabinet) and task stay as the cell has them.
SHARED_CELL12 = Path(__file__).resolve().parents[1] / "examples" / "cells" / "cell12"
SMALL_CELL12 = {"parameters": {"xs": [0.0, 0.5], "zh": [2.6], "zl": [1.0, 1.2], "ys": [0.6]},
                "segments": [["C", "E"], ["E", "B"]], "n_points": 20}


def write_small_cell12(directory) -> Path:
    """The shared cell12 with :data:`SMALL_CELL12`'s settings, as a user's copy in
    ``directory`` (``cell12-small.yaml`` and its ``machine.stl``); the YAML's path."""
    import shutil

    import yaml

    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    data = yaml.safe_load((SHARED_CELL12 / "cell12.yaml").read_text())
    for name, values in SMALL_CELL12["parameters"].items():
        data["layout"]["parameters"][name]["values"] = values
    path = data["path"]
    used = {v for seg in SMALL_CELL12["segments"] for v in seg}
    path["via_points"] = {k: v for k, v in path["via_points"].items() if k in used}
    path["segments"], path["n_points"] = SMALL_CELL12["segments"], SMALL_CELL12["n_points"]
    data["name"] = "cell12-small"
    shutil.copy(SHARED_CELL12 / "machine.stl", d / "machine.stl")
    (d / "cell12-small.yaml").write_text(yaml.safe_dump(data, sort_keys=False))
    return d / "cell12-small.yaml"
