"""``rcdpr path CASE [--out DIR] [--route K]``: optimal route over the via points and segments
of a problem (paper §3.4) and its discretization; writes CSV, JSON and a PNG.
"""

from __future__ import annotations

import csv
import io
import json
import pathlib

import numpy as np

from rcdpr.atomic import atomic_write_text
from rcdpr.cli import output_dir
from rcdpr.errors import PathError
from rcdpr.model.files import output_file

HELP = "route (Chinese postman + Eulerian trail) and discretized task path of a case (paper §3.4)"


def add_arguments(parser) -> None:
    parser.add_argument("case", help="bundled case name (e.g. tubular-outer), problem YAML, "
                                     "or a path YAML (*.path.yaml)")
    parser.add_argument("--out", default=".", help="output directory (default: current)")
    parser.add_argument("--route", type=int, default=None,
                        help="which optimal route, 0-based (default: the path's 'route', 0)")
    parser.add_argument("--no-plot", action="store_true", help="skip the PNG")


def _discretize(case: str, route):
    """-> (name, discretized Path, environment or None) of a problem or a ``*.path.yaml`` file."""
    from rcdpr.path import build_path, load_path_spec
    p = pathlib.Path(case)
    if p.name.endswith(".path.yaml") and p.is_file():
        return p.name[:-len(".path.yaml")], build_path(load_path_spec(p), np.eye(3), route=route), None
    from rcdpr.model import load_problem
    problem = load_problem(case)
    if problem.path is None:
        raise PathError("path", f"case {case!r} has no path (or its path file is missing)")
    env = problem.environment
    if route is None:
        return problem.name, problem.discretized_path(), env
    # another of the equally short routes than the problem's own (route 0)
    return problem.name, build_path(problem.path, np.asarray(problem.task.rotation, float), route=route), env


def records(path):
    """Rows (dicts) of the discretized path: index, x, y, z, qx, qy, qz, qw, segment, leg,
    via, via_name.
    """
    q = path.quaternions()
    names = {}
    for n, idx in path.via_indices.items():
        for i in idx:
            names[i] = n
    rows = []
    for i in range(path.n_points):
        x, y, z = path.positions[i]
        rows.append(dict(index=i, x=float(x), y=float(y), z=float(z), qx=float(q[i, 0]),
                         qy=float(q[i, 1]), qz=float(q[i, 2]), qw=float(q[i, 3]),
                         segment=int(path.segment[i]), leg=int(path.leg[i]),
                         via=bool(path.is_via[i]), via_name=names.get(i, "")))
    return rows


def run(args) -> int:
    if args.route is not None and args.route < 0:
        raise PathError("route", f"must be >= 0, got {args.route}")
    name, path, env = _discretize(args.case, args.route)
    out = output_dir(args.out)
    rows = records(path)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]))
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{v:.9g}" if isinstance(v, float) else int(v) if isinstance(v, bool) else v)
                    for k, v in r.items()})
    files = [output_file(out, f"{name}.path.csv"), output_file(out, f"{name}.path.json")]
    atomic_write_text(files[0], buf.getvalue())
    doc = dict(case=name, n_points=path.n_points, length=path.length,
               covered_length=path.covered_length, closed=path.closed, route=path.route,
               route_index=path.route_index, route_options=path.route_options,
               supplementary=[list(s) for s in path.supplementary],
               segments=[list(s) for s in path.segments], n_covered=path.n_covered,
               via_points={k: v.tolist() for k, v in path.via_points.items()},
               via_indices=path.via_indices,
               leg_supplementary=path.leg_supplementary.tolist(),
               quaternion_convention="x y z w", points=rows)
    atomic_write_text(files[1], json.dumps(doc, indent=1) + "\n")
    if not args.no_plot:
        from rcdpr.plots.plot_path import plot_path
        files.append(output_file(out, f"{name}.path.png"))
        plot_path(path, files[2], environment=env, title=name)
    opts = "more than 1000 (or not all counted)" if path.route_options is None else str(path.route_options)
    print(f"case {name}: {len(path.via_points)} via points, {path.n_covered} segments "
          f"({path.covered_length:.3f} m)")
    print(f"supplementary segments ({len(path.supplementary)}, "
          f"{path.length - path.covered_length:.3f} m): "
          + (", ".join(f"{a}-{b}" for a, b in path.supplementary) or "none"))
    print(f"route {path.route_index} of {opts} optimal, Eulerian "
          f"{'cycle' if path.closed else 'path'}, {len(path.route)} via-point visits: "
          + " ".join(path.route))
    print(f"length {path.length:.3f} m, n_P = {path.n_points}, max spacing "
          f"{np.linalg.norm(np.diff(path.positions, axis=0), axis=1).max():.4f} m")
    for f in files:
        print(f"wrote {f}")
    return 0
