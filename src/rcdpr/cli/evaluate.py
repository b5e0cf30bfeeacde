"""``rcdpr evaluate CASE --queries FILE.json``: evaluate single (configuration, position) pairs.

FILE is a JSON list of objects ``{"config": <index> | {"<param>": value, ...},
"position": [x, y, z]}`` (optionally ``"rotation"``: a 3x3 matrix, default the task's). The
command prints a JSON list with one object per query, computed by
:func:`rcdpr.constraints.evaluate.evaluate_poses` (the kernels of the feasibility map). JSON has no
infinities: a non-finite number is the string ``"-inf"``, ``"inf"`` or ``"nan"`` (the
``-inf`` capacity margin of a rank-deficient wrench matrix, an ``inf`` distance without
obstacles, ``nan`` errors without tension distribution), which ``float()`` reads back in
Python (``float("-inf")``) and which no number can be confused with; ``null`` means "none"
(no object, no tension distribution: ``tensions``).

Each object also has a ``diagnosis`` (:mod:`rcdpr.constraints.diagnosis`): ``cables`` (per
cable, 0-based: the nearest environment object and its distance, the nearest other cable and
its distance [m]) and ``violations`` (per violated constraint its culprit). ``--format text``
prints the same as a readable report instead of JSON.
"""

from __future__ import annotations

import json
import math
import sys

import numpy as np

from rcdpr.errors import ProblemError

HELP = ("evaluate the constraints of single (configuration, position) queries and say why they fail "
        "(JSON in; JSON or text out)")

_KEYS = {"config", "position", "rotation"}


def add_arguments(parser):
    parser.add_argument("case", help="bundled case name (e.g. tubular-outer) or problem YAML file")
    parser.add_argument("--queries", required=True, metavar="FILE.json",
                        help='JSON list of {"config": index | {param: value}, "position": [x, y, z]}; '
                             "'-' reads standard input")
    parser.add_argument("--format", choices=("json", "text"), default="json",
                        help="json (default): a JSON list, one object per query; text: a readable "
                             "report per query (constraints, per-cable nearest object and cable, "
                             "the culprit of each violation)")


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def parse_queries(problem, data):
    """Validate decoded JSON queries; returns (indices (n,), positions (n, 3), rotations (n,3,3))."""
    if not isinstance(data, list):
        raise ProblemError("queries", f"expected a JSON list of queries, got {type(data).__name__}")
    if not data:
        raise ProblemError("queries", "is empty; give at least one query")
    cs = problem.configurations()
    idx, pos, rot = [], [], []
    default_rot = np.asarray(problem.task.rotation, float)
    for k, q in enumerate(data):
        f = f"queries[{k}]"
        if not isinstance(q, dict):
            raise ProblemError(f, f"expected an object with 'config' and 'position', got {type(q).__name__}")
        extra = sorted(set(q) - _KEYS)
        if extra:
            raise ProblemError(f"{f}.{extra[0]}", f"unknown key; expected {sorted(_KEYS)}")
        for need in ("config", "position"):
            if need not in q:
                raise ProblemError(f"{f}.{need}", "missing")
        c = q["config"]
        if isinstance(c, dict):
            try:
                j = cs.index_of(c)
            except ProblemError as exc:
                sub = exc.field.split(".", 1)[1] if exc.field.startswith("parameters.") else exc.field
                raise ProblemError(f"{f}.config.{sub}" if sub else f"{f}.config", exc.problem) from None
        elif isinstance(c, int) and not isinstance(c, bool):
            j = c
            if not 0 <= j < cs.n_configs:
                raise ProblemError(f"{f}.config", f"configuration index {j} out of range 0..{cs.n_configs - 1}")
        else:
            raise ProblemError(f"{f}.config", "expected an integer index or an object {parameter: value}")
        p = q["position"]
        if not (isinstance(p, list) and len(p) == 3 and all(_is_number(x) for x in p)):
            raise ProblemError(f"{f}.position", "expected a list of 3 numbers [x, y, z] in metres")
        if not all(math.isfinite(float(x)) for x in p):
            raise ProblemError(f"{f}.position", "contains NaN or infinite values")
        if "rotation" in q:
            r = q["rotation"]
            ok = (isinstance(r, list) and len(r) == 3 and all(isinstance(row, list) and len(row) == 3
                                                              and all(_is_number(x) for x in row) for row in r))
            if not ok:
                raise ProblemError(f"{f}.rotation", "expected a 3x3 list of numbers")
            R = np.asarray(r, float)
            if not np.all(np.isfinite(R)):
                raise ProblemError(f"{f}.rotation", "contains NaN or infinite values")
            if np.abs(R.T @ R - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0:
                raise ProblemError(f"{f}.rotation", "is not a rotation matrix")
        else:
            R = default_rot
        idx.append(j)
        pos.append([float(x) for x in p])
        rot.append(R)
    return np.asarray(idx, np.int64), np.asarray(pos, float), np.asarray(rot, float)


def _num(x):
    """A float, or ``"inf"`` / ``"-inf"`` / ``"nan"`` (JSON has no such numbers)."""
    x = float(x)
    return x if math.isfinite(x) else ("nan" if math.isnan(x) else "inf" if x > 0 else "-inf")


def results_json(problem, idx, pos, diag) -> list[dict]:
    """One JSON-able dict per query (``diag``: a :class:`~rcdpr.constraints.diagnosis.PoseDiagnosis`)."""
    from rcdpr.constraints.diagnosis import cables, object_ref, violations
    from rcdpr.constraints.evaluate import failed_names

    cs = problem.configurations()
    ev = diag.evaluation
    out = []
    for k in range(len(ev)):
        has_t = bool(np.all(np.isfinite(ev.tensions[k])))
        out.append({
            "config": int(idx[k]),
            "parameters": {n: float(v) for n, v in cs.parameters(int(idx[k])).items()},
            "position": [float(x) for x in pos[k]],
            "feasible": bool(ev.feasible[k]),
            "wrench_feasible": bool(ev.wrench_feasible[k]),
            "capacity_margin": _num(ev.capacity_margin[k]),
            "tensions": [float(t) for t in ev.tensions[k]] if has_t else None,
            "tension_norm": _num(ev.tension_norm[k]),
            "position_error": _num(ev.position_error[k]),
            "orientation_error": _num(ev.orientation_error[k]),
            "cable_cable_min_distance": _num(ev.cable_cable_min_distance[k]),
            "cable_interference": bool(ev.cable_interference[k]),
            "environment_min_distance": _num(ev.environment_min_distance[k]),
            "environment_collision": bool(ev.environment_collision[k]),
            "pose_error_ok": bool(ev.pose_error_ok[k]),
            "failed": failed_names(int(ev.failed[k])),
            "diagnosis": {"platform_inside": object_ref(problem.environment,
                                                        int(diag.platform_inside[k])),
                          "cables": _finite(cables(problem, diag, k)),
                          "violations": _finite(violations(problem, diag, k))},
        })
    return out


def _finite(x):
    """``x`` with every non-finite float as its string (:func:`_num`)."""
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_finite(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return _num(x)
    return x


def _mm(x) -> str:
    return "-" if x is None else x if isinstance(x, str) else f"{x * 1e3:.1f} mm"


def results_text(problem, results: list[dict]) -> list[str]:
    """The report of ``--format text``: one block per query of :func:`results_json`."""
    env = problem.environment
    lines = []
    for k, r in enumerate(results):
        params = " ".join(f"{n}={v:g}" for n, v in r["parameters"].items())
        margin = r["capacity_margin"]
        lines += [f"query {k}: config {r['config']} ({params}) at {r['position']} m",
                  f"  feasible: {'yes' if r['feasible'] else 'no'}"
                  + (f"   violated: {', '.join(r['failed'])}" if r["failed"] else ""),
                  f"  capacity margin: {margin if isinstance(margin, str) else f'{margin:.6g} N'}   "
                  f"cable-cable min: {_mm(r['cable_cable_min_distance'])}   "
                  f"environment min: {_mm(r['environment_min_distance'])}",
                  "  cable  nearest object" + " " * 34 + "distance   nearest cable  distance"]
        for c in r["diagnosis"]["cables"]:
            o = c["nearest_object"]
            name = "-" if o is None else env.label(o["index"]).removeprefix("environment.")
            lines.append(f"  {c['cable']:>5}  {name:<48} {_mm(c['object_distance']):>9}   "
                         f"{c['nearest_cable']:>13}  {_mm(c['cable_distance']):>8}")
        inside = r["diagnosis"]["platform_inside"]
        if inside is not None:
            lines.append(f"  the platform point lies inside {env.label(inside['index'])}")
        for v in r["diagnosis"]["violations"]:
            lines.append(f"  {v['constraint']}: {v['culprit']}")
    return lines


def read_queries(path: str):
    try:
        text = sys.stdin.read() if path == "-" else open(path, encoding="utf-8").read()
    except OSError as exc:
        raise ProblemError("queries", f"cannot read {path!r}: {exc.strerror}") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise ProblemError("queries", f"malformed JSON: {exc.msg} at line {exc.lineno} column {exc.colno}") from None


def run(args) -> int:
    from rcdpr.constraints.diagnosis import diagnose_poses
    from rcdpr.model import load_problem

    problem = load_problem(args.case)
    data = read_queries(args.queries)
    idx, pos, rot = parse_queries(problem, data)
    results = results_json(problem, idx, pos, diagnose_poses(problem, idx, pos, rot))
    if args.format == "text":
        sys.stdout.write("\n".join(results_text(problem, results)) + "\n")
    else:
        json.dump(results, sys.stdout, indent=2)
        sys.stdout.write("\n")
    return 0
