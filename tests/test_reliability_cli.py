"""The remaining tracebacks become one-line errors (exit 2).

Before: ``--out /proc/forbidden`` ended in ``FileNotFoundError`` (map, render, plan); a
random-bytes STL reported a missing ``charset_normalizer`` module; ``/dev/zero`` or a
directory as a mesh said "does not exist"; messages showed ``np.float64(0.25)``.
"""

from __future__ import annotations

import pathlib
import re

import numpy as np
import pytest

from rcdpr.cli import main
from rcdpr.errors import PlanningError, ProblemError, plain
from rcdpr.io.plan_io import save_map
from test_planning import random_case

CASES = pathlib.Path(__file__).resolve().parents[1] / "src" / "rcdpr" / "cases"
FORBIDDEN = "/proc/forbidden"


@pytest.fixture
def case(tmp_path) -> pathlib.Path:
    """tubular-inner with a 40-point path, in ``tmp_path``."""
    (tmp_path / "tubular-inner.path.yaml").write_text(
        (CASES / "tubular-inner.path.yaml").read_text().replace("n_points: 500", "n_points: 40"))
    f = tmp_path / "p.yaml"
    f.write_text((CASES / "tubular-inner.yaml").read_text())
    return f


def _one_line_error(capsys, command):
    err = capsys.readouterr().err
    lines = [x for x in err.splitlines() if x.strip() and "feasibility map" not in x]
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith(f"rcdpr {command}: error: "), err
    return lines[0]


@pytest.mark.parametrize("command, extra", [("path", ["--no-plot"]), ("render", []),
                                            ("map", ["--no-cache", "--quiet", "--no-plot"])])
def test_unwritable_out_is_a_one_line_error(case, capsys, command, extra):
    assert main([command, str(case), "--out", FORBIDDEN] + extra) == 2
    line = _one_line_error(capsys, command)
    assert f"--out: cannot create '{FORBIDDEN}'" in line


def test_out_that_is_a_file(case, tmp_path, capsys):
    (tmp_path / "afile").write_text("x")
    assert main(["render", str(case), "--out", str(tmp_path / "afile")]) == 2
    assert "is not a directory" in _one_line_error(capsys, "render")


def test_plan_out_forbidden(tmp_path, capsys):
    fm, cs = random_case(5, n_c=4, n_p=20)
    save_map(tmp_path / "m.npz", fm, cs)
    rc = main(["plan", "--map", str(tmp_path / "m.npz"), "--h1", "2", "--h2", "0",
               "--out", FORBIDDEN])
    assert rc == 2
    assert f"--out: cannot create '{FORBIDDEN}'" in _one_line_error(capsys, "plan")


# --- meshes ---------------------------------------------------------------------------------

def _with_mesh(case: pathlib.Path, file: str) -> pathlib.Path:
    text = case.read_text()
    text = re.sub(r"\nenvironment:.*?(?=\n\w)",
                  f"\nenvironment:\n  objects:\n    - {{type: mesh, file: '{file}'}}\n", text,
                  flags=re.S)
    case.write_text(text)
    return case


@pytest.mark.parametrize("make, fragment", [
    (lambda d: (d / "rnd.stl").write_bytes(np.random.default_rng(1).bytes(2000)) and "rnd.stl",
     "not a mesh file of a known format"),
    (lambda d: (d / "adir").mkdir() or "adir", "is a directory, not a mesh file"),
    (lambda d: "/dev/zero", "is not a regular file"),
    (lambda d: "missing.stl", "does not exist"),
])
def test_bad_mesh_files(case, tmp_path, capsys, make, fragment):
    _with_mesh(case, make(tmp_path))
    assert main(["path", str(case), "--out", str(tmp_path), "--no-plot"]) == 2
    line = _one_line_error(capsys, "path")
    assert "environment.objects[0].file" in line and fragment in line, line
    assert "charset_normalizer" not in line


# --- numpy reprs ----------------------------------------------------------------------------

def test_messages_show_plain_numbers(case, tmp_path, capsys):
    case.write_text(case.read_text().replace("values: [0.0, 0.25, 0.5,", "values: [0.0, 0.25, 0.25,"))
    assert main(["path", str(case), "--out", str(tmp_path), "--no-plot"]) == 2
    line = _one_line_error(capsys, "path")
    assert "duplicate value 0.25 (same as entry 1)" in line and "np." not in line


def test_exit_point_outside_base_plain(case, tmp_path, capsys):
    case.write_text(case.read_text().replace("    min: [-ws/2, -ls/2, 0.0]",
                                             "    min: [-ws/2, -ls/2, 1.0]"))
    assert main(["path", str(case), "--out", str(tmp_path), "--no-plot"]) == 2
    line = _one_line_error(capsys, "path")
    assert "= 0.25 lies outside layout.base [1.0, 4.0]" in line and "np." not in line


def test_plain():
    assert plain("np.float64(0.25) np.int64(-3) np.str_('a') np.True_ [np.float64(-inf)]") == \
        "0.25 -3 'a' True [-inf]"
    assert plain("numpy.linalg np.linalg.norm(x)") == "numpy.linalg np.linalg.norm(x)"
    e = ProblemError("f", f"got {np.float64(0.5)!r}")
    assert e.problem == "got 0.5" and str(e) == "f: got 0.5"
    assert str(PlanningError(f"at {np.int64(7)!r}")) == "at 7"


def test_memory_budget_flag(case, tmp_path, capsys, monkeypatch):
    """``rcdpr --memory-budget SIZE``: the map of 810 x 40 cells does not fit in 100 KiB."""
    from rcdpr import admission

    monkeypatch.delenv(admission.MEMORY_ENV, raising=False)
    argv = ["map", str(case), "--no-cache", "--quiet", "--no-plot", "--out", str(tmp_path / "o")]
    assert main(["--memory-budget", "100K"] + argv) == 2
    line = _one_line_error(capsys, "map")
    assert "memory budget of 100.0 KiB" in line and line.startswith("rcdpr map: error: layout.")
    assert admission.MEMORY_ENV not in __import__("os").environ      # restored
    assert main(["--memory-budget", "lots"] + argv) == 2
    assert admission.MEMORY_ENV in _one_line_error(capsys, "map")
