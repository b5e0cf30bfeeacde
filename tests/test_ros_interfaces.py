"""The conventions of the ``rcdpr_msgs`` interfaces, from their files (no ROS needed).

* every error code is unique across all interfaces (``NONE = 0`` excepted), and the one table in
  ``docs/ros.md`` lists exactly the codes the files define;
* every cable index is 0-based (the fields' comments say so), as in plan files and the core;
* the names the nodes use are relative (no leading ``/``), under ``rcdpr/``, so that a namespace
  (``rcdpr bringup --namespace``, ``-r __ns:=``) moves all of them;
* ``rcdpr bringup --namespace / --with-drivers / -p`` build the commands and the parameter file
  that namespaced nodes match.
"""

from __future__ import annotations

import ast
import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
MSGS = ROOT / "rcdpr_msgs"
_CONST = re.compile(r"^\s*(\w+)\s+([A-Z][A-Z0-9_]*)\s*=\s*(-?\d+)")
_FIELD = re.compile(r"^\s*([\w/]+(?:\[\d*\])?)\s+([a-z]\w*)\b")


def interface_files():
    return sorted(p for ext in ("msg", "srv", "action") for p in (MSGS / ext).glob(f"*.{ext}"))


def error_codes() -> list[tuple[str, str, int]]:
    """``(interface, NAME, code)`` of every constant of a section that has an ``error_code``."""
    out = []
    for f in interface_files():
        for section in f.read_text().split("\n---"):
            lines = [ln.split("#")[0] for ln in section.splitlines()]
            if not any((m := _FIELD.match(ln)) and m.group(2) == "error_code" for ln in lines):
                continue
            out += [(f"{f.parent.name}/{f.stem}", m.group(2), int(m.group(3)))
                    for ln in lines if (m := _CONST.match(ln))]
    return out


def docs_table() -> list[tuple[str, str, int]]:
    """Rows ``| code | NAME | interface | meaning |`` of the error-code table of docs/ros.md."""
    text = (ROOT / "docs" / "ros.md").read_text()
    block = text.split("### Error codes", 1)[1].split("\n#", 1)[0]
    rows = []
    for line in block.splitlines():
        cells = [c.strip().strip("`") for c in line.strip().strip("|").split("|")]
        if len(cells) >= 3 and cells[0].isdigit():
            rows.append((cells[2], cells[1], int(cells[0])))
    return rows


def test_every_interface_with_an_error_code_has_codes():
    have = {i for i, _, _ in error_codes()}
    assert have == {"action/ComputeFeasibilityMap", "action/ExecutePlan",
                    "srv/GetConfiguration", "srv/PlanReconfiguration"}


def test_no_two_error_codes_share_a_number():
    codes = error_codes()
    assert all(c == 0 for _, n, c in codes if n == "NONE") and \
        {i for i, n, _ in codes if n == "NONE"} == {i for i, _, _ in codes}
    seen: dict[int, tuple[str, str]] = {}
    for interface, name, code in codes:
        if name == "NONE":
            continue
        assert code not in seen, f"{interface}.{name} = {code} is also {seen[code]}"
        seen[code] = (interface, name)
    # each interface keeps its own band of 100
    for interface, name, code in codes:
        if name != "NONE":
            bands = {c // 100 for i, n, c in codes if i == interface and n != "NONE"}
            assert len(bands) == 1, interface


def test_the_check_catches_a_clash(tmp_path, monkeypatch):
    """The parser sees a duplicate (the test above can fail)."""
    for ext in ("msg", "srv", "action"):
        (tmp_path / ext).mkdir()
    (tmp_path / "srv" / "A.srv").write_text("string x\n---\nuint16 NONE = 0\nuint16 X = 201\n"
                                            "uint16 error_code\n")
    (tmp_path / "srv" / "B.srv").write_text("---\nuint16 NONE = 0\nuint16 Y = 201  # c\n"
                                            "uint16 error_code  # code\n")
    monkeypatch.setattr(__import__(__name__), "MSGS", tmp_path)
    with pytest.raises(AssertionError, match="201"):
        test_no_two_error_codes_share_a_number()


def test_the_docs_table_lists_exactly_the_codes_of_the_files():
    assert sorted(docs_table()) == sorted(c for c in error_codes() if c[1] != "NONE")


def test_the_conversions_code_names_exist_in_the_interfaces():
    """Every name ``error_code_of`` can answer is a constant of the planner's responses."""
    tree = ast.parse((ROOT / "rcdpr_planner" / "rcdpr_planner" / "conversions.py").read_text())
    table = next(n.value for n in tree.body if isinstance(n, ast.Assign)
                 and getattr(n.targets[0], "id", "") == "_CODES")
    names = {e.value for entry in table.elts for e in entry.elts[1].elts}
    plan = {n for i, n, _ in error_codes() if i == "srv/PlanReconfiguration"}
    assert names <= plan


# ----------------------------------------------------------------------------- cable indices
def test_cable_fields_are_documented_zero_based():
    fields = []
    for f in interface_files():
        for line in f.read_text().splitlines():
            m = _FIELD.match(line.split("#")[0])
            if m and m.group(2) == "cable":
                fields.append((f.stem, line))
    assert {s for s, _ in fields} == {"ExitPoint", "ExitPointChange", "ExitPointMove",
                                      "ReconfigurationAck"}
    for stem, line in fields:
        assert "0-based" in line and "1-based" not in line, (stem, line)
    for f in interface_files():
        assert "1-based" not in f.read_text(), f.name


# ----------------------------------------------------------------------------- names
_NAME_CALL = re.compile(r"(?:create_service|create_client|create_publisher|create_subscription|"
                        r"ActionServer|ActionClient|\bpub)\(\s*(?:self|node)?,?\s*[\w.]+,\s*"
                        r"['\"]([^'\"]+)")


#: Names set by a parameter (rcl does not remap action names): their defaults, and the
#: heartbeat topic derived from them (``<action>/heartbeat``).
_NAME_PARAM = re.compile(r"declare\(self, '(?:action_name|feasibility_action)', '([^']+)'")


#: A name defined once in rcdpr_ros.topics: ``NAME = 'text'``.
_NAME_CONST = re.compile(r"^([A-Z_]+) = '([^']+)'", re.M)


def _node_names():
    topics = (ROOT / "rcdpr_ros" / "rcdpr_ros" / "topics.py").read_text()
    for const, name in _NAME_CONST.findall(topics):
        yield "topics.py", name
        if const == "COMPUTE_FEASIBILITY_MAP":        # the action's heartbeat topic
            yield "topics.py", name + "/heartbeat"
    for pkg in ("rcdpr_planner", "rcdpr_feasibility"):
        for f in sorted((ROOT / pkg / pkg).glob("*.py")):
            text = re.sub(r"\s+", " ", f.read_text())
            for m in _NAME_CALL.finditer(text):
                yield f.name, m.group(1)
            for m in _NAME_PARAM.finditer(text):
                yield f.name, m.group(1)
                yield f.name, m.group(1) + "/heartbeat"


def test_every_name_is_relative_and_under_rcdpr():
    names = list(_node_names())
    assert len(names) >= 15, names
    for module, name in names:
        assert not name.startswith("/") and name.startswith("rcdpr/"), (module, name)
    got = {n for _, n in names}
    assert {"rcdpr/plan_reconfiguration", "rcdpr/get_configuration",
            "rcdpr/compute_feasibility_map", "rcdpr/compute_feasibility_map/heartbeat",
            "rcdpr/execute_plan", "rcdpr/setpoint_violations", "rcdpr/confirm_support"} <= got


# ----------------------------------------------------------------------------- bringup
def test_bringup_namespace_drivers_and_overrides(tmp_path):
    import yaml

    from rcdpr.errors import ProblemError
    from rcdpr_planner import bringup as B

    assert B.normalize_namespace("cell1/") == "/cell1" and B.normalize_namespace("") == ""
    assert B.normalize_namespace("/a/b_2") == "/a/b_2"
    for bad in ("1x", "a-b", "a/b c"):
        with pytest.raises(ProblemError, match="--namespace"):
            B.normalize_namespace(bad)
    cmds = B.commands(tmp_path / "p.yaml", namespace="/cell1", with_drivers=True)
    assert list(cmds) == ["feasibility_node", "planner_node", "rcdpr_executor",
                          "rcdpr_sim_pulley_driver", "rcdpr_sim_winch_driver"]
    for name, argv in cmds.items():
        assert argv[argv.index("--ros-args"):] == ["--ros-args", "-r", f"__node:={name}", "-r",
                                                   "__ns:=/cell1", "--params-file",
                                                   str(tmp_path / "p.yaml")]
    assert "-r __ns" not in " ".join(B.commands(tmp_path / "p.yaml")["planner_node"])
    # the packaged file: /**/NAME sections (any namespace), read back as NAME
    sections = B.read_params(B.default_params_file())
    assert set(B.NODES) <= set(sections)
    raw = yaml.safe_load(B.default_params_file().read_text())
    assert all(k.startswith("/**/") for k in raw if k != "/**")        # + the shared section
    assert raw["/**"] == {"ros__parameters": {"robot_file": "tubular-outer"}}
    over = B.parse_overrides(["planner_node.cache_dir=/tmp/m", "rcdpr_executor.rate=50.0",
                              "planner_node.data_dirs=[/a, /b]"])
    assert over == {"planner_node": {"cache_dir": "/tmp/m", "data_dirs": ["/a", "/b"]},
                    "rcdpr_executor": {"rate": 50.0}}
    derived = B.derived_params({"planner_node": {"ros__parameters": {"x": 1}}}, over)
    assert derived["/**/planner_node"] == {"ros__parameters": {
        "x": 1, "cache_dir": "/tmp/m", "data_dirs": ["/a", "/b"]}}
    assert derived["/**/rcdpr_executor"] == {"ros__parameters": {"rate": 50.0}}
    assert set(derived) == {"/**/" + n for n in B.NODES}        # one section per node, no /**
    # the shared section is folded into every node's own (a node's own value wins)
    shared = B.derived_params({"/**": {"ros__parameters": {"robot_file": "r", "x": 0}},
                               "planner_node": {"ros__parameters": {"x": 1}}})
    assert shared["/**/planner_node"]["ros__parameters"] == {"robot_file": "r", "x": 1}
    assert shared["/**/rcdpr_sim_pulley_driver"]["ros__parameters"] == {"robot_file": "r",
                                                                        "x": 0}
    for bad in ("planner_node=3", "nope.x=1", "planner_node.x"):
        with pytest.raises(ProblemError, match="^-p"):
            B.parse_overrides([bad])


def test_bringup_robot_puts_every_node_on_one_cell(tmp_path, capsys):
    """``--robot CELL.yaml``: robot_file of all five nodes (absolute), the cell's directory in
    the data_dirs of the two nodes that resolve request files (kept: the file's own entries);
    a bundled case adds no directory; a missing file or a YAML without robot/layout is one
    error naming --robot."""
    from cellutil import write_cell12
    from rcdpr.errors import ProblemError
    from rcdpr_planner import bringup as B

    cell = write_cell12(tmp_path / "cells")
    sections = {"planner_node": {"ros__parameters": {"data_dirs": ["/srv/data", ""]}}}
    got = B.robot_parameters(str(cell), sections)
    assert set(got) == set(B.NODES)
    assert {v["robot_file"] for v in got.values()} == {str(cell.resolve())}
    assert got["planner_node"]["data_dirs"] == ["/srv/data", str(cell.parent.resolve())]
    assert got["feasibility_node"]["data_dirs"] == [str(cell.parent.resolve())]
    assert "data_dirs" not in got["rcdpr_executor"]
    assert B.robot_parameters("tubular-inner")["rcdpr_sim_winch_driver"] == {
        "robot_file": "tubular-inner"}
    for bad, needle in ((tmp_path / "missing.yaml", "neither a bundled case"),
                        (tmp_path / "cells" / "machine.stl", "--robot")):
        with pytest.raises(ProblemError, match="--robot") as e:
            B.robot_parameters(str(bad))
        assert needle in str(e.value)
    # the dry run shows one derived file; it holds the robot for every node
    import argparse
    parser = argparse.ArgumentParser()
    B.add_arguments(parser)
    assert B.run(parser.parse_args(["--robot", str(cell), "--with-drivers", "--dry-run"])) == 0
    out = capsys.readouterr().out
    assert out.count("--params-file") == 5
