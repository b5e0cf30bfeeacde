"""PlanSettings: the one definition of the planning defaults, validation naming the field, and
agreement with the ``rcdpr plan`` flags and ``PlanReconfiguration.srv``."""

import math
import re
from pathlib import Path

import pytest

from rcdpr.planning.settings import BUDGET_KINDS, DEFAULTS, PLANNERS, PlanSettings, SettingsError

SRV = Path(__file__).resolve().parents[1] / "rcdpr_msgs" / "srv" / "PlanReconfiguration.srv"


def test_defaults_are_the_case_study_ones():
    assert DEFAULTS == PlanSettings("mu1", "paper", 20, 0.25, None, "changes")
    assert PLANNERS == ("paper", "exact") and BUDGET_KINDS == ("changes", "reconfigurations")


@pytest.mark.parametrize("kw, field", [
    ({"objective": "mu9"}, "objective"), ({"objective": "lex:mu2,mu1"}, "objective"),
    ({"objective": 3}, "objective"), ({"planner": "astar"}, "planner"),
    ({"h1": 0}, "h1"), ({"h1": 2.5}, "h1"), ({"h1": True}, "h1"),
    ({"h2": 1.5}, "h2"), ({"h2": -0.1}, "h2"), ({"h2": math.nan}, "h2"), ({"h2": "x"}, "h2"),
    ({"budget": -1}, "budget"), ({"budget": 1.5}, "budget"), ({"budget": False}, "budget"),
    ({"budget_kind": "points"}, "budget_kind")])
def test_bad_settings_name_the_field(kw, field):
    with pytest.raises(SettingsError) as e:
        PlanSettings(**kw)
    assert e.value.field == field and str(e.value).startswith(f"{field}: ")


def test_settings_are_frozen_hashable_and_normalized():
    import numpy as np
    s = PlanSettings(h1=np.int64(5), h2=1, budget=np.int32(3))
    assert type(s.h1) is int and type(s.h2) is float and type(s.budget) is int
    assert hash(s) == hash(PlanSettings(h1=5, h2=1.0, budget=3)) and s == s.replace()
    with pytest.raises(AttributeError):
        s.h1 = 3
    assert s.replace(h1=7).h1 == 7 and s.h1 == 5
    with pytest.raises(SettingsError):
        s.replace(h2=2.0)


def _srv_request():
    """``{field: (default or None, comment)}`` of the request part of the .srv."""
    out = {}
    for line in SRV.read_text().split("---")[0].splitlines():
        m = re.match(r"^(\S+)\s+(\w+)(?:\s+([^#\s]+))?\s*(?:#\s*(.*))?$", line.strip())
        if m and not line.startswith("#"):
            out[m.group(2)] = (m.group(3), m.group(4) or "")
    return out


def test_the_srv_documents_the_same_defaults():
    req = _srv_request()
    assert int(req["h1"][0]) == DEFAULTS.h1 and f"means {DEFAULTS.h1}" in req["h1"][1]
    assert float(req["h2"][0]) == DEFAULTS.h2 and f"means {DEFAULTS.h2}" in req["h2"][1]
    assert int(req["budget"][0]) == -1 and DEFAULTS.budget is None and "-1 = none" in \
        req["budget"][1]
    assert f'empty = "{DEFAULTS.objective}"' in req["objective"][1]
    assert f'empty = "{DEFAULTS.planner}"' in req["planner"][1]
    assert all(f'"{p}"' in req["planner"][1] for p in PLANNERS)
    assert f'empty = "{DEFAULTS.budget_kind}"' in req["budget_kind"][1]
    assert all(f'"{k}"' in req["budget_kind"][1] for k in BUDGET_KINDS)


def test_rcdpr_plan_flags_default_to_the_settings():
    from rcdpr.cli import build_parser
    args = build_parser().parse_args(["plan", "x"])
    assert (args.objective, args.planner, args.h1, args.h2, args.budget, args.budget_kind) == \
        (DEFAULTS.objective, DEFAULTS.planner, DEFAULTS.h1, DEFAULTS.h2, DEFAULTS.budget,
         DEFAULTS.budget_kind)
    assert build_parser().parse_args(["plan", "x", "--cost", "mu4"]).objective == "mu4"


# ----------------------------------------------------------------------------- one definition
#: Scripts that run a plan with the default settings: they take them from PlanSettings (leave the
#: option out, or read DEFAULTS), never restate them.
ROOT = Path(__file__).resolve().parents[1]
SETTING_SCRIPTS = ["scripts/demo.sh", "docker/task.sh", "bench/gallery.py"]
_FIELDS = ("objective", "planner", "h1", "h2", "budget", "budget_kind")


def shell_copies(text: str) -> list[str]:
    """Settings defaults written into a shell script: ``${RCDPR_DEMO_H1:-20}`` (any literal
    fallback of a settings variable) or ``--h1 20`` with the default's value."""
    out = [m.group(0) for m in re.finditer(r"\$\{RCDPR_DEMO_(\w+):-([^$}][^}]*)\}", text)
           if m.group(1).lower() in _FIELDS]
    for f in _FIELDS:
        value = getattr(DEFAULTS, f)
        if value is not None:
            flag = "--" + f.replace("_", "-")
            out += re.findall(rf"{flag}[ =]['\"]?{re.escape(str(value))}['\"]?(?![\w.])", text)
    return out


def python_copies(source: str) -> list[str]:
    """A settings field given its default value in a dict literal or a call's keywords."""
    import ast
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Dict):
            pairs = [(k.value, v) for k, v in zip(node.keys, node.values)
                     if isinstance(k, ast.Constant)]
        elif isinstance(node, ast.Call):
            pairs = [(k.arg, k.value) for k in node.keywords]
        else:
            continue
        out += [f"{k}={v.value!r} (line {node.lineno})" for k, v in pairs
                if k in _FIELDS and isinstance(v, ast.Constant) and v.value is not None
                and type(v.value) is type(getattr(DEFAULTS, k)) and v.value == getattr(DEFAULTS, k)]
    return out


def test_the_copy_detectors_find_a_copy():
    assert shell_copies('--h1 "${RCDPR_DEMO_H1:-20}" --h2 0.25 --planner paper') == [
        "${RCDPR_DEMO_H1:-20}", "--planner paper", "--h2 0.25"]
    assert shell_copies('H1="${RCDPR_DEMO_H1:-$H1}" --h1 "$H1" --h2 0.5 --planner exact') == []
    assert sorted(python_copies('f({"objective": "mu1", "planner": "exact"}, h1=20, h2=0.3)')) \
        == ["h1=20 (line 1)", "objective='mu1' (line 1)"]


@pytest.mark.parametrize("script", SETTING_SCRIPTS)
def test_scripts_take_the_planning_defaults_from_plan_settings(script):
    text = (ROOT / script).read_text()
    copies = python_copies(text) if script.endswith(".py") else shell_copies(text)
    assert copies == [], f"{script} restates PlanSettings' defaults: {copies}"


def test_the_demo_reads_the_defaults_from_the_library():
    import subprocess
    import sys
    text = (ROOT / "scripts" / "demo.sh").read_text()
    m = re.search(r"read -r OBJECTIVE PLANNER H1 H2 < <\(\"\$ENV\" python -c '([^']+)'\)", text)
    assert m, "demo.sh: the line reading the planning defaults was not found"
    res = subprocess.run([sys.executable, "-c", m.group(1)], capture_output=True, text=True,
                         timeout=60)
    assert res.stdout.split() == [DEFAULTS.objective, DEFAULTS.planner, str(DEFAULTS.h1),
                                  str(DEFAULTS.h2)], res.stderr
