"""``rcdpr plan`` runs the plan checks: verification between the path points (an
error unless ``--allow-violations``) and the reconfiguration sequences, written into the plan."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from maputil import PLAN_ARGS, write_outer_case

from rcdpr.cli import main
from rcdpr.model import parse_problem

ARGS = PLAN_ARGS


def write_case(tmp_path, extra_objects=()):
    return write_outer_case(tmp_path, extra_objects=extra_objects)


@pytest.fixture()
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("RCDPR_CACHE", str(tmp_path / "cache"))


def test_plan_reports_and_writes_the_checks(tmp_path, cache, capsys):
    case = write_case(tmp_path)
    out = tmp_path / "out"
    assert main(["plan", str(case), *ARGS, "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "verification between the points (10x" in text and "no violation" in text
    assert "platform must be supported in" in text
    d = json.loads((out / "plan.json").read_text())
    assert d["meta"]["verification"]["ok"] is True
    assert d["meta"]["verification"]["refine"] == 10
    for k, st in enumerate(d["steps"]):
        if k == 0:
            assert "sequence" not in st
            continue
        seq = st["sequence"]
        assert [c["cable"] for c in st["changes"]] == seq["order"]
        assert seq["wrench"] in ("task", "weight", "none") and isinstance(seq["supported"], bool)
    y = yaml.safe_load((out / "plan.yaml").read_text())
    assert y["steps"][1]["sequence"] == d["steps"][1]["sequence"]


def test_violation_between_points_is_an_error_unless_allowed(tmp_path, cache, capsys):
    """A 1 cm sphere on cable 2 half-way along one interval of the plan: the map (path points
    only) does not see it, the plan is the same, the 10x verification finds it."""
    case = write_case(tmp_path)
    first = tmp_path / "first"
    assert main(["plan", str(case), *ARGS, "--out", str(first)]) == 0
    d = json.loads((first / "plan.json").read_text())
    problem = parse_problem(yaml.safe_load(case.read_text()), base_dir=tmp_path)
    path = problem.discretized_path()
    i = 420                                              # an interval inside the last step
    c = d["assignment"][i]
    t = 0.5 * (path.positions[i] + path.positions[i + 1])
    a = problem.configurations().exit_points(np.array([c]))[0, 2]
    b = t + path.rotations[i] @ problem.robot.anchors[2]
    sphere = {"type": "sphere", "name": "probe", "center": [float(x) for x in (a + b) / 2],
              "radius": 0.01}
    case2 = write_case(tmp_path, [sphere])
    capsys.readouterr()
    out = tmp_path / "out"
    assert main(["plan", str(case2), *ARGS, "--out", str(out)]) == 2
    cap = capsys.readouterr()
    assert "environment_collision" in cap.err and f"worst 0 at interval {i} (P{i}->P{i + 1}) at 0.50" in cap.err
    assert "--allow-violations" in cap.err
    assert not (out / "plan.json").exists()                # nothing written
    assert main(["plan", str(case2), *ARGS, "--out", str(out), "--allow-violations"]) == 0
    d2 = json.loads((out / "plan.json").read_text())
    assert d2["assignment"] == d["assignment"]
    v = d2["meta"]["verification"]
    assert v["ok"] is False
    assert [(x["constraint"], x["worst"]["interval"]) for x in v["violations"]] == \
        [("environment_collision", i)]


def test_map_file_alone_skips_the_checks(tmp_path, cache, capsys):
    case = write_case(tmp_path)
    from rcdpr.io.plan_io import save_map
    from rcdpr.mapping.engine import compute_map

    problem = parse_problem(yaml.safe_load(case.read_text()), base_dir=tmp_path)
    save_map(tmp_path / "m.npz", compute_map(problem), problem.configurations())
    assert main(["plan", "--map", str(tmp_path / "m.npz"), *ARGS]) == 0
    assert "skipped" in capsys.readouterr().out


def test_bad_refine(tmp_path, cache, capsys):
    case = write_case(tmp_path)
    assert main(["plan", str(case), *ARGS, "--verify-refine", "0"]) == 2
    assert "error: refine:" in capsys.readouterr().err
