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
