"""A problem with every obstacle type, for the picture tests (issue 15.3).

The user's cell of ``docs/problem-format.md`` (a box machine and an STL column) plus an
overhead pipe (capsule), a tank (cylinder) and a lamp (sphere). The pipe is placed where the
upper cables of some configurations cross it, so that a picture has a cable in collision.
"""

from __future__ import annotations

import pathlib

import numpy as np
import trimesh
import yaml

from test_model import doc_example

#: Obstacle types of :func:`every_obstacle_cell`, and their names.
KINDS = {"box": "machine", "mesh": "column", "capsule": "pipe", "cylinder": "tank",
         "sphere": "lamp"}

EXTRA_OBJECTS = [
    {"type": "capsule", "name": "pipe", "p0": [-1.4, -0.8, 2.3], "p1": [1.4, -0.8, 2.3],
     "radius": 0.04},
    {"type": "cylinder", "name": "tank", "p0": [1.0, 0.6, 0.0], "p1": [1.0, 0.6, 0.5],
     "radius": 0.15},
    {"type": "sphere", "name": "lamp", "center": [0.0, 0.55, 2.1], "radius": 0.12},
]


def write_every_obstacle_cell(directory) -> pathlib.Path:
    """Write ``cell.yaml`` and ``column.stl`` into ``directory``; return the YAML file."""
    d = pathlib.Path(directory)
    data = yaml.safe_load(doc_example())
    data["name"] = "every-obstacle-cell"
    machine = data["environment"]["objects"][0]        # smaller, nearer the wall: the cell
    machine["size"] = [0.5, 0.4, 0.5]                  # keeps a plan (with the doc's machine
    machine["pose"]["position"] = [-0.8, 0.45, 0.25]   # almost every cable hits it)
    data["environment"]["objects"].extend(EXTRA_OBJECTS)
    (d / "cell.yaml").write_text(yaml.safe_dump(data, sort_keys=False))
    trimesh.creation.cylinder(radius=0.15, height=0.8).export(d / "column.stl")
    return d / "cell.yaml"


def every_obstacle_cell(directory):
    """The problem of :func:`write_every_obstacle_cell`, loaded."""
    from rcdpr.model import load_problem

    return load_problem(write_every_obstacle_cell(directory))


def colour_pixels(png, color: str, tol: float = 0.03) -> int:
    """Number of pixels of ``png`` within ``tol`` (per channel) of the hex ``color``."""
    from matplotlib import image as mpimg

    from rcdpr.plots.scene import hex_to_rgb

    img = mpimg.imread(png)[..., :3]
    return int((np.abs(img - np.array(hex_to_rgb(color))) <= tol).all(axis=-1).sum())
