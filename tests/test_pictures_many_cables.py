"""Pictures for any number of cables: one colour per cable, distinct up to 24, labelled; the
platform outline in ``rcdpr render``; a 12-cable user cell (tests/cellutil.py) drawn.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from rcdpr.plots.draw import platform_outline
from rcdpr.plots.scene import CABLE_COLORS, cable_palette, hex_to_rgb

from cellutil import write_cell12


def _lab(hex_color: str) -> np.ndarray:
    """CIE L*a*b* (D65) of an sRGB colour, from the standard formulas."""
    rgb = np.array(hex_to_rgb(hex_color))
    lin = np.where(rgb > 0.04045, ((rgb + 0.055) / 1.055) ** 2.4, rgb / 12.92)
    xyz = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722],
                    [0.0193, 0.1192, 0.9505]]) @ lin / np.array([0.95047, 1.0, 1.08883])
    f = np.where(xyz > 0.008856, np.cbrt(xyz), 7.787 * xyz + 16 / 116)
    return np.array([116 * f[1] - 16, 500 * (f[0] - f[1]), 200 * (f[1] - f[2])])


def test_24_cable_colours_are_distinct():
    assert len(set(CABLE_COLORS)) == len(CABLE_COLORS) == 24
    labs = [_lab(c) for c in CABLE_COLORS]
    worst = min(np.linalg.norm(a - b) for a, b in itertools.combinations(labs, 2))
    assert worst > 27.0                                 # CIE76; "just noticeable" is ~2.3
    assert cable_palette(12) == list(CABLE_COLORS[:12])
    assert cable_palette(25)[24] == CABLE_COLORS[0]     # repeats only beyond 24 (labels then)


def test_platform_outline_of_a_box_is_its_12_edges():
    half = np.array([0.2, 0.15, 0.1])
    corners = np.array(list(itertools.product([-1, 1], repeat=3))) * half
    anchors = np.vstack([corners, [[0, 0, 0.1], [0.2, 0, 0]]])   # a face centre, an edge point
    edges = platform_outline(anchors, [1.0, 2.0, 3.0], np.eye(3))
    assert edges.shape == (12, 2, 3)
    lengths = sorted(np.round(np.linalg.norm(edges[:, 1] - edges[:, 0], axis=1), 9))
    assert lengths == [0.2] * 4 + [0.3] * 4 + [0.4] * 4
    assert np.allclose(np.abs(edges - [1.0, 2.0, 3.0]).max(axis=(0, 1)), half)
    flat = platform_outline(corners[::2], [0, 0, 0], np.eye(3))    # z = -h: coplanar
    assert flat.shape == (4, 2, 3)


@pytest.fixture(scope="module")
def cell12(tmp_path_factory):
    from rcdpr.model import load_problem

    return load_problem(write_cell12(tmp_path_factory.mktemp("cell12")))


def test_render_of_a_12_cable_cell_draws_every_cable_and_the_platform(tmp_path, cell12):
    from rcdpr.plots.render import render_problem

    assert cell12.robot.n_cables == 12
    info = render_problem(cell12, tmp_path / "r.png", config=1)
    assert sum(g.startswith("cable:") for g in info["gids"]) == 2 * 12
    assert {f"cable:{i}" for i in range(12)} <= set(info["gids"])
    # the 12 anchors span a box (8 corners): its 12 edges, in both views
    assert info["platform_edges"] == 12 and info["gids"].count("platform") == 2 * 12
    assert info["overlaps"] == []
    bare = render_problem(cell12, tmp_path / "bare.png")          # no configuration: still drawn
    assert bare["platform_edges"] == 12 and bare["cables"] == 0


def test_report_lines_of_12_cables_have_12_colours_and_labels():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import to_hex

    from rcdpr.plots.bag_report import _cable_lines

    t = np.linspace(0.0, 1.0, 5)
    data = np.arange(5 * 12, dtype=float).reshape(5, 12)
    names = [f"cable_{i}" for i in range(12)]
    fig, ax = plt.subplots()
    try:
        lines = _cable_lines(ax, t, data, names)
        assert [to_hex(ln.get_color()) for ln in lines] == list(CABLE_COLORS[:12])
        labels = [a for a in ax.texts if a.get_gid() == "cable-label"]
        assert [a.get_text() for a in labels] == names
        assert [to_hex(a.get_color()) for a in labels] == list(CABLE_COLORS[:12])
    finally:
        plt.close(fig)
