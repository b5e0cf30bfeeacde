"""The shape of the core: imports point down the layers, no import cycle, no ROS in ``src/rcdpr``.

The layers (bottom first) follow the paper's steps; a module may import its own layer and the
layers below it, never a layer above::

    errors, atomic, rotations, parsing, admission, deadline, progress   (bottom: everyone uses them)
    path          Step IV    path spec, route, discretization (knows nothing of a Problem)
    model         Steps I-IV robot, layout + configuration set, task, environment, Problem
    cases                    the bundled case files (data only: their generator is not library)
    constraints   Step V     statics, wrench, stiffness, collision, evaluate + kernels
    mapping       Step VI    map identity (key), engine, store, FeasibilityMap
    planning      Steps VII-X selection, graph, costs, switch structure, planners
    execution                cable states along a plan, bags
    app                      services the nodes and the CLI adapt: execution session, ...
    io, plots                files and pictures
    cli                      the ``rcdpr`` command (top)

``path`` sits below ``model`` because a :class:`~rcdpr.model.Problem` holds a
:class:`~rcdpr.path.PathSpec` and discretizes it (``Problem.discretized_path``), while the path
code needs nothing of the problem.

Every ``import`` statement counts, also those inside functions: a late import does not hide a
cycle from these tests. The checker is run on a small synthetic package too, to show that it
does find an upward import, a cycle and a ROS import.

The case study's calibration and documentation code (``bench/casestudy``: the generator of the
bundled case files, the score against the paper, the §4 analysis and its page) is not library:
no module of ``src/rcdpr`` or of the ROS packages imports it or any script of ``bench/``.
"""

from __future__ import annotations

import ast
import pathlib
import textwrap

import pytest

SRC = pathlib.Path(__file__).resolve().parents[1] / "src"

#: Rank of every top-level part of ``rcdpr`` (higher may import lower or equal, never higher).
LAYERS = {
    "__init__": 0, "errors": 0, "atomic": 0, "rotations": 0,  # __init__: the version only
    "parsing": 0, "admission": 0, "deadline": 0,  # strict YAML, size limits, deadlines (14)
    "progress": 0,  # the progress callback of every long stage
    "path": 1,
    "model": 2,
    "cases": 3,  # the bundled case files (their generator and score live in bench/casestudy)
    "constraints": 3,
    "mapping": 4,
    "planning": 5,
    "execution": 6,
    "app": 7,  # the application layer the nodes and the CLI are adapters over
    "io": 8, "plots": 8,
    "cli": 9,
    "__main__": 10,
}

#: Top-level names of ROS packages the core must never import.
ROS_PACKAGES = ("rclpy", "rosidl_runtime_py", "rcl_interfaces", "rcdpr_msgs", "rcdpr_planner",
                "rcdpr_feasibility", "rcdpr_ros", "launch", "launch_ros", "ament_index_python")

#: The ROS packages of this repository and which of them each may import: the shared helpers
#: (``rcdpr_ros``) import neither node package, and neither node package imports the other.
NODE_PACKAGES = {"rcdpr_ros": set(), "rcdpr_feasibility": {"rcdpr_ros"},
                 "rcdpr_planner": {"rcdpr_ros"}}


def module_files(src: pathlib.Path, package: str) -> dict[str, pathlib.Path]:
    """``{dotted module name: file}`` of every module of ``package`` under ``src``."""
    out = {}
    for f in sorted((src / package).rglob("*.py")):
        parts = list(f.relative_to(src).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = f
    return out


def imports_of(file: pathlib.Path, name: str, modules: dict) -> set[str]:
    """Every module (of ``modules`` or outside) that ``file`` imports, anywhere in the file."""
    tree = ast.parse(file.read_text(encoding="utf-8"), str(file))
    is_pkg = file.name == "__init__.py"
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative import
                base = name.split(".") if is_pkg else name.split(".")[:-1]
                base = base[:len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            for a in node.names:
                sub = f"{target}.{a.name}"
                out.add(sub if sub in modules else target)
    return out


def import_graph(src: pathlib.Path, package: str) -> dict[str, set[str]]:
    """``{module: imported modules}`` for every module of ``package``."""
    modules = module_files(src, package)
    return {name: imports_of(f, name, modules) for name, f in modules.items()}


def part_of(module: str, package: str) -> str:
    """The top-level part (``model``, ``errors``, ``__init__``, ...) a module belongs to."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def upward_imports(graph: dict, package: str, layers: dict) -> list[str]:
    """``"a -> b"`` for every import of a higher layer (or of a part with no layer)."""
    bad = []
    for mod, deps in sorted(graph.items()):
        here = layers.get(part_of(mod, package))
        for dep in sorted(deps):
            if dep != package and not dep.startswith(package + "."):
                continue
            there = layers.get(part_of(dep, package))
            if here is None or there is None or there > here:
                bad.append(f"{mod} (layer {here}) -> {dep} (layer {there})")
    return bad


def cycles(graph: dict) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan), plus self-imports."""
    internal = {m: {d for d in deps if d in graph} for m, deps in graph.items()}
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(internal[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1 or v in internal[v]:
                out.append(sorted(comp))

    for v in sorted(internal):
        if v not in index:
            visit(v)
    return out


def ros_imports(graph: dict) -> list[str]:
    """``"a -> b"`` for every import of a ROS package."""
    return [f"{m} -> {d}" for m, deps in sorted(graph.items()) for d in sorted(deps)
            if d.split(".")[0] in ROS_PACKAGES]


# ----------------------------------------------------------------------------- the core
GRAPH = import_graph(SRC, "rcdpr")


def test_every_part_has_a_layer():
    assert {part_of(m, "rcdpr") for m in GRAPH} <= set(LAYERS)
    assert len(GRAPH) > 40  # the walk found the package


def test_imports_point_down_the_layers():
    assert upward_imports(GRAPH, "rcdpr", LAYERS) == []


def test_no_import_cycle():
    assert cycles(GRAPH) == []


def test_core_never_imports_ros():
    assert ros_imports(GRAPH) == []


# ----------------------------------------------------------------------------- ROS packages
ROS_GRAPHS = {pkg: import_graph(SRC.parent / pkg, pkg) for pkg in NODE_PACKAGES}


def cross_imports(graphs: dict, allowed: dict) -> list[str]:
    """``"a -> b"`` for every import of another of ``graphs``' packages that ``allowed`` does not
    permit (also a node package by the core: ``src/rcdpr`` is checked by ros_imports)."""
    return [f"{m} -> {d}" for pkg, graph in sorted(graphs.items())
            for m, deps in sorted(graph.items()) for d in sorted(deps)
            if d.split(".")[0] in graphs and d.split(".")[0] not in allowed[pkg] | {pkg}]


@pytest.mark.parametrize("pkg", list(NODE_PACKAGES))
def test_ros_package_found_and_without_cycle(pkg):
    assert len(ROS_GRAPHS[pkg]) >= 3, pkg     # the walk found the package's modules
    assert cycles(ROS_GRAPHS[pkg]) == []


def test_no_node_package_imports_another():
    assert cross_imports(ROS_GRAPHS, NODE_PACKAGES) == []


def test_cross_import_checker_finds_one():
    graphs = {"a": {"a.x": {"b.y", "c"}}, "b": {"b.y": {"a.x"}}, "c": {"c": set()}}
    assert cross_imports(graphs, {"a": {"c"}, "b": set(), "c": set()}) == ["a.x -> b.y",
                                                                       "b.y -> a.x"]


# ----------------------------------------------------------------------------- not library
BENCH = SRC.parent / "bench"
#: Top-level names of what ``bench/`` holds: its scripts and the ``casestudy`` package.
BENCH_MODULES = frozenset({f.stem for f in BENCH.glob("*.py")} | {
    d.name for d in BENCH.iterdir() if (d / "__init__.py").is_file()})


def bench_imports(graphs) -> list[str]:
    """``"a -> b"`` for every import of a script or package of ``bench/`` by one of ``graphs``."""
    return [f"{m} -> {d}" for graph in graphs for m, deps in sorted(graph.items())
            for d in sorted(deps) if d.split(".")[0] in BENCH_MODULES]


def test_calibration_code_is_outside_the_library():
    assert "casestudy" in BENCH_MODULES and "calibrate_reconstruction" in BENCH_MODULES
    assert bench_imports([GRAPH, *ROS_GRAPHS.values()]) == []
    # the bundled cases are data: no generator, score, analysis or docs page in the library
    assert [m for m in GRAPH if m.startswith("rcdpr.cases.")] == []
    assert {"rcdpr.planning.analysis", "rcdpr.io.section4"} & set(GRAPH) == set()
    assert (SRC / "rcdpr" / "cases" / "tubular-outer.yaml").is_file()


def test_bench_import_checker_finds_one():
    graph = {"rcdpr.x": {"casestudy.tubular", "numpy"}, "rcdpr.y": {"rcdpr.x"}}
    assert bench_imports([graph]) == ["rcdpr.x -> casestudy.tubular"]


# ----------------------------------------------------------------------------- the checker
def _package(tmp_path, files: dict) -> pathlib.Path:
    for rel, text in files.items():
        f = tmp_path / "pkg" / rel
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text(textwrap.dedent(text))
    return tmp_path


def test_checker_finds_an_upward_import_a_cycle_and_ros(tmp_path):
    src = _package(tmp_path, {
        "__init__.py": "",
        "low/__init__.py": "",
        "low/a.py": "def f():\n    from pkg.high import b  # late, still counted\n",
        "high/__init__.py": "",
        "high/b.py": "from pkg.low import a\nfrom . import c\n",
        "high/c.py": "import rclpy\nfrom .b import x\n",
    })
    graph = import_graph(src, "pkg")
    layers = {"low": 0, "high": 1, "__init__": 2}
    assert graph["pkg.high.b"] == {"pkg.low.a", "pkg.high.c"}
    assert upward_imports(graph, "pkg", layers) == ["pkg.low.a (layer 0) -> pkg.high.b (layer 1)"]
    assert cycles(graph) == [["pkg.high.b", "pkg.high.c", "pkg.low.a"]]
    assert ros_imports(graph) == ["pkg.high.c -> rclpy"]


def test_checker_passes_a_clean_package(tmp_path):
    src = _package(tmp_path, {
        "__init__.py": "from pkg.high.b import g\n",
        "low/__init__.py": "from pkg.low.a import f\n",
        "low/a.py": "import numpy\ndef f():\n    return 1\n",
        "high/__init__.py": "",
        "high/b.py": "from pkg.low import f\ndef g():\n    return f()\n",
    })
    graph = import_graph(src, "pkg")
    layers = {"low": 0, "high": 1, "__init__": 2}
    assert upward_imports(graph, "pkg", layers) == []
    assert cycles(graph) == []


# ----------------------------------------------------------------------------- one definition
#: Where the code of the core and of the ROS packages may do each of these things.
ROOT = SRC.parent
CODE = [f for d in ("src/rcdpr", "rcdpr_ros", "rcdpr_feasibility", "rcdpr_planner")
        for f in sorted((ROOT / d).rglob("*.py"))]


def _rel(f):
    return str(f.relative_to(ROOT))


def places(predicate, files=None) -> list[str]:
    """``file:line`` of every AST node of ``files`` (default: the code) for which
    ``predicate(node)`` is true."""
    out = []
    for f in CODE if files is None else files:
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"), str(f))):
            if predicate(node):
                out.append(f"{_rel(f)}:{node.lineno}")
    return out


def _calls(name):
    def pred(node):
        if not isinstance(node, ast.Call):
            return False
        fn = node.func
        return (isinstance(fn, ast.Name) and fn.id == name) or (isinstance(fn, ast.Attribute) and fn.attr == name)
    return pred


def _defines(pattern):
    import re
    rx = re.compile(pattern)
    return lambda node: isinstance(node, (ast.FunctionDef, ast.ClassDef)) and bool(rx.fullmatch(node.name))


def _map_field_list(node):
    """A literal list / tuple / set / dict of the map's array names (other than FIELDS)."""
    if isinstance(node, ast.Dict):
        items = node.keys
    elif isinstance(node, (ast.List, ast.Tuple, ast.Set)):
        items = node.elts
    else:
        return False
    names = {i.value for i in items if isinstance(i, ast.Constant) and isinstance(i.value, str)}
    return {"capacity_margin", "tension_norm", "position_error"} <= names <= _MAP_FIELDS


_MAP_FIELDS = {"feasible", "capacity_margin", "tension_norm", "position_error", "failed"}


def _hand_quaternion(node):
    """The textbook quaternion -> matrix entry ``1 - 2 * (y * y + z * z)`` written out."""
    return isinstance(node, ast.BinOp) and ast.unparse(node).replace(" ", "") == "1-2*(y*y+z*z)"


def _canonical_json(node):
    """``json.dumps(..., sort_keys=True, separators=...)``: the canonical JSON a content hash
    is taken of."""
    return _calls("dumps")(node) and {"sort_keys", "separators"} <= {k.arg for k in node.keywords}


def _cost_names(node):
    """A literal tuple / list of exactly the five cost names mu1 ... mu5."""
    return isinstance(node, (ast.Tuple, ast.List)) and [
        getattr(e, "value", None) for e in node.elts] == ["mu1", "mu2", "mu3", "mu4", "mu5"]


def _ros_name(node):
    """A topic / service / action name written out: a string that is exactly ``rcdpr/...``
    (or ``/rcdpr/...``)."""
    import re
    return isinstance(node, ast.Constant) and isinstance(node.value, str) and bool(
        re.fullmatch(r"/?rcdpr/[a-z_]+(/[a-z_]+)*", node.value))


def _qos(node):
    """A QoS written out: ``QoSProfile(...)``, or a bare depth as a publisher's /
    subscription's QoS argument."""
    if _calls("QoSProfile")(node):
        return True
    position = {"create_publisher": 2, "create_subscription": 3}
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) \
            and node.func.attr in position:
        qos = node.args[position[node.func.attr]:][:1] + [
            k.value for k in node.keywords if k.arg == "qos_profile"]
        return any(isinstance(q, ast.Constant) and isinstance(q.value, int) for q in qos)
    return False


#: Distinctive values of the paper's Table 2 (the plans' μ2, μ4, μ5) and Table 3 (μ2, μ3, μ4, μ5).
_PAPER_TABLE_VALUES = {234.8, 578.1, 233.9, 281.3, 615.0, 232.8, 260.4, 751.2, 504.5, 238.9, 542.3,
                       203.5, 561.8, 158.5, 526.31, 157.0, 841.99, 365.67, 166.67, 331.0, 625.81,
                       205.69}


def _paper_table_value(node):
    """A float literal that is one of the paper's Table 2-3 numbers."""
    return isinstance(node, ast.Constant) and type(node.value) is float and \
        node.value in _PAPER_TABLE_VALUES


ONE_PLACE = {
    "jsonable": (_defines(r"_?jsonable"), ["src/rcdpr/mapping/key.py"]),
    "map field list": (_map_field_list, ["src/rcdpr/mapping/fmap.py"]),
    "quaternion -> matrix": (lambda n: _calls("from_quat")(n) or _hand_quaternion(n), ["src/rcdpr/rotations.py"]),
    "roll/pitch/yaw -> matrix": (lambda n: _calls("from_euler")(n) or _defines("rpy_to_matrix")(n),
                                 ["src/rcdpr/rotations.py"]),
    # Problem -> Path: Problem.discretized_path(); `rcdpr path` builds files and other routes
    "build_path": (_calls("build_path"), ["src/rcdpr/model/problem.py", "src/rcdpr/cli/path.py"]),
    "canonical-JSON hash": (_canonical_json, ["src/rcdpr/mapping/key.py"]),
    "matrix -> quaternion": (_calls("as_quat"), ["src/rcdpr/rotations.py"]),
    # the nodes' names and QoS; the bag keeps its (absolute) topic names in the core, which
    # imports no ROS (tests/ros/test_topics.py checks the two agree)
    "topic / service / action name": (_ros_name, ["rcdpr_ros/rcdpr_ros/topics.py",
                                                  "src/rcdpr/execution/bag.py"]),
    "QoS profile": (_qos, ["rcdpr_ros/rcdpr_ros/topics.py"]),
}
#: The same, where also the scripts and the case-study code of ``bench/`` count (they had copies).
ONE_PLACE_WITH_BENCH = {
    "cost names mu1..mu5": (_cost_names, ["src/rcdpr/planning/costs.py"]),
    "the paper's Tables 2-3": (_paper_table_value, ["bench/casestudy/paper.py"]),
}
BENCH_CODE = sorted(BENCH.rglob("*.py"))


@pytest.mark.parametrize("what", list(ONE_PLACE) + list(ONE_PLACE_WITH_BENCH))
def test_one_definition(what):
    predicate, allowed = {**ONE_PLACE, **ONE_PLACE_WITH_BENCH}[what]
    found = places(predicate, CODE + (BENCH_CODE if what in ONE_PLACE_WITH_BENCH else []))
    assert found, f"{what}: the definition itself was not found (the check is broken)"
    assert sorted({p.rsplit(":", 1)[0] for p in found}) == sorted(allowed), found
