"""The every-obstacle cell of the documentation images, for the picture tests.

The cell itself is :data:`rcdpr.plots.gallery.EVERY_OBSTACLE_CELL` (one definition for the
images and the tests): a box machine, an STL column, a capsule pipe, a cylinder tank and a
sphere lamp.
"""

from __future__ import annotations

import numpy as np

from rcdpr.plots.gallery import CELL_PLAN, write_every_obstacle_cell

__all__ = ["KINDS", "CELL_PLAN", "write_every_obstacle_cell", "every_obstacle_cell",
           "colour_pixels"]

#: Obstacle types of the cell and their names.
KINDS = {"box": "machine", "mesh": "column", "capsule": "pipe", "cylinder": "tank",
         "sphere": "lamp"}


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
