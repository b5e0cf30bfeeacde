"""Tests of rcdpr.plots.render and the ``rcdpr render`` subcommand."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib import image as mpimg

from rcdpr.cli import main
from rcdpr.model import load_problem, parse_problem
from rcdpr.plots.render import render_problem

from test_model import small_problem


@pytest.fixture(scope="module")
def outer():
    return load_problem("tubular-outer")


def _png(path):
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    return mpimg.imread(path)


def test_render_counts_match_the_problem(tmp_path, outer):
    cs = outer.configurations()
    info = render_problem(outer, tmp_path / "a.png", config=123, path_positions=None)
    points, _ = cs.distinct_exit_points()
    # independent count of the distinct exit-point locations over all cables
    expected = len({tuple(p) for p in cs.exit_points().reshape(-1, 3).tolist()})
    assert info["grid_points"] == expected
    assert info["objects"] == 20 and info["cables"] == 8 and info["path_points"] == 0
    img = _png(tmp_path / "a.png")
    assert img.shape[0] > 400 and img.shape[1] > 800
    assert img[..., :3].std() > 0.05  # not a blank canvas
    assert not any(p.name.startswith(".") for p in tmp_path.iterdir())  # temp file replaced


def test_render_explicit_path_and_small_problem(tmp_path):
    p = parse_problem(small_problem())
    path = np.linspace([-0.5, 0, 1], [0.5, 0, 1], 11)
    info = render_problem(p, tmp_path / "s.png", config=0, path_positions=path,
                          platform_position=[0, 0, 1.0])
    assert info["path_points"] == 11 and info["objects"] == 1 and info["cables"] == 6
    _png(tmp_path / "s.png")


def test_render_bad_config(tmp_path, outer):
    from rcdpr.errors import ProblemError
    with pytest.raises(ProblemError, match="out of range"):
        render_problem(outer, tmp_path / "x.png", config=14400)
    assert not (tmp_path / "x.png").exists()
    from rcdpr.plots.render import draw_problem
    with pytest.raises(ProblemError) as e:
        draw_problem(None, outer, view="side")
    assert e.value.field == "view"


def test_cli_render(tmp_path, capsys):
    assert main(["render", "tubular-inner", "--config", "5", "--out", str(tmp_path), "--no-path"]) == 0
    out = capsys.readouterr().out.strip()
    assert out.endswith("tubular-inner-config5.png")
    _png(tmp_path / "tubular-inner-config5.png")


def test_cli_render_errors(tmp_path, capsys):
    assert main(["render", "no-such-case", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rcdpr render: error:") and "tubular-outer" in err
    (tmp_path / "a-file").write_text("")
    assert main(["render", "tubular-inner", "--out", str(tmp_path / "a-file")]) == 2
    assert "--out" in capsys.readouterr().err
    assert main(["render", "tubular-inner", "--config", "810", "--out", str(tmp_path)]) == 2
    assert "out of range" in capsys.readouterr().err
