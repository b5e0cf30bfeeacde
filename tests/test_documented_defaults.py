"""The packaged parameter file holds only defaults, and the docs state the same defaults.

Three sources must agree for every node parameter: the default a node declares (the literal in
its ``declare(node, 'NAME', DEFAULT, ...)`` call, read from the sources with ``ast``), the
value in the packaged parameter file ``rcdpr_planner/config/rcdpr.yaml`` (``rcdpr bringup``'s
and the launch file's default), and the value the docs give (``docs/ros.md``,
``docs/executor.md``: "`NAME` [unit] (VALUE ...)"). No ROS import: the files are parsed.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
PACKAGED = ROOT / "rcdpr_planner" / "config" / "rcdpr.yaml"
NODE_SOURCES = sorted(p for pkg in ("rcdpr_feasibility", "rcdpr_planner", "rcdpr_ros")
                      for p in (ROOT / pkg).rglob("*.py") if "test" not in p.parts)
#: documented defaults checked against the packaged file: (doc, node section, parameter)
DOCUMENTED = [
    ("docs/executor.md", "rcdpr_executor", "rate"),
    ("docs/executor.md", "rcdpr_executor", "ack_timeout"),
    ("docs/ros.md", "feasibility_node", "workers"),
    ("docs/ros.md", "feasibility_node", "max_queued_goals"),
    ("docs/ros.md", "feasibility_node", "heartbeat_period"),
    ("docs/ros.md", "planner_node", "map_timeout"),
    ("docs/ros.md", "planner_node", "server_timeout"),
    ("docs/ros.md", "planner_node", "liveness_timeout"),
    ("docs/ros.md", "planner_node", "max_maps_in_memory"),
    ("docs/ros.md", "planner_node", "num_threads"),
    ("docs/ros.md", "planner_node", "verify_refine"),
]


def packaged() -> dict:
    """``{node: {param: value}}`` of the packaged file (``/**/NAME`` as NAME, ``/**`` kept)."""
    data = yaml.safe_load(PACKAGED.read_text())
    return {k.removeprefix("/**/"): v["ros__parameters"] for k, v in data.items()}


#: the default of a declaration this file cannot evaluate without ROS
COMPUTED = object()


def _name_pattern(node) -> str | None:
    """The parameter name of a ``declare`` call as a regex (f-strings: ``.+`` per field)."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return re.escape(node.value)
    if isinstance(node, ast.JoinedStr):
        return "".join(re.escape(v.value) if isinstance(v, ast.Constant) else ".+"
                       for v in node.values)
    return None


def _default(node, imports: dict):
    """A literal default, or a constant imported by name (``NAME``, ``module.NAME``) from a
    module that imports without ROS (the core, the topic names)."""
    import importlib
    try:
        return ast.literal_eval(node)
    except ValueError:
        try:
            if isinstance(node, ast.Name) and node.id in imports:
                module, name = imports[node.id]
                return getattr(importlib.import_module(module), name)
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) \
                    and node.value.id in imports:                       # admission.X, T.X
                module, name = imports[node.value.id]
                return getattr(importlib.import_module(f"{module}.{name}"), node.attr)
        except (ImportError, AttributeError):
            pass
        raise ValueError(ast.dump(node)) from None


def declared_defaults() -> dict:
    """``{name pattern: [default, ...]}`` of every ``declare(node, NAME, DEFAULT, ...)``."""
    out: dict = {}
    for f in NODE_SOURCES:
        tree = ast.parse(f.read_text(), str(f))
        imports = {a.asname or a.name: (n.module, a.name) for n in ast.walk(tree)
                   if isinstance(n, ast.ImportFrom) and n.module for a in n.names}
        for call in ast.walk(tree):
            if isinstance(call, ast.Call) and getattr(call.func, "id", None) == "declare" \
                    and len(call.args) >= 3 and _name_pattern(call.args[1]):
                try:
                    value = _default(call.args[2], imports)
                except ValueError:               # computed (joint names of m cables) or from
                    value = COMPUTED             # a module that needs ROS (topic names)
                out.setdefault(_name_pattern(call.args[1]), []).append(value)
    return out


def defaults_of(name: str, declared: dict) -> list:
    return [d for pattern, ds in declared.items() if re.fullmatch(pattern, name) for d in ds]


def documented(doc: str, name: str) -> str:
    """The value in "`NAME` [unit] (VALUE ..." of ``doc`` (the first such mention)."""
    text = (ROOT / doc).read_text()
    m = re.search(rf"`{name}`(?:\s*\[[^\]]*\])?\s*\(\s*([-0-9.]+)", text)
    assert m, f"{doc} gives no default of {name!r} as `{name}` (VALUE)"
    return m.group(1)


def test_the_packaged_file_holds_only_the_declared_defaults():
    declared = declared_defaults()
    assert declared, "no declare(...) call found in the node sources"
    mismatched = []
    for node, params in packaged().items():
        for name, value in params.items():
            ds = defaults_of(name, declared)
            if not ds:
                mismatched.append(f"{node}.{name}: declared by no node")
            elif COMPUTED not in ds and not any(value == d and type(value) is type(d)
                                                for d in ds):
                mismatched.append(f"{node}.{name}: packaged {value!r}, declared {ds!r}")
    assert mismatched == []


def test_the_robot_is_one_shared_parameter():
    p = packaged()
    assert p["/**"] == {"robot_file": "tubular-outer"}
    assert not [n for n, params in p.items() if n != "/**" and "robot_file" in params]
    # the feasibility and planner nodes, the executor and the winch driver
    assert declared_defaults()[re.escape("robot_file")] == ["tubular-outer"] * 4


@pytest.mark.parametrize("doc, node, name", DOCUMENTED, ids=[f"{n}.{p}" for _, n, p in DOCUMENTED])
def test_documented_defaults_equal_the_packaged_file(doc, node, name):
    assert float(documented(doc, name)) == float(packaged()[node][name])


def test_the_check_can_fail(tmp_path, monkeypatch):
    bad = tmp_path / "docs" / "x.md"
    bad.parent.mkdir()
    bad.write_text("parameters: `rate` (20 Hz), `map_timeout` [s] (600)")
    monkeypatch.setattr(__import__(__name__), "ROOT", tmp_path)
    assert documented("docs/x.md", "rate") == "20" != str(packaged()["rcdpr_executor"]["rate"])
    assert documented("docs/x.md", "map_timeout") == "600"
