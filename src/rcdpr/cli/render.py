"""``rcdpr render CASE [--config INDEX] [--out DIR]``: a PNG of a problem description."""

from __future__ import annotations


from rcdpr.cli import output_dir

HELP = "render a problem (base, exit-point grid, obstacles, path, cables of a configuration) to PNG"


def add_arguments(parser) -> None:
    parser.add_argument("case", metavar="CASE", help="bundled case name (e.g. tubular-outer) or YAML file")
    parser.add_argument("--config", type=int, default=None, metavar="INDEX",
                        help="configuration index whose exit points and cables are drawn")
    parser.add_argument("--out", default=".", metavar="DIR", help="output directory (default: .)")
    parser.add_argument("--position", type=float, nargs=3, default=None, metavar=("X", "Y", "Z"),
                        help="platform position for the cables [m] (default: first path point)")
    parser.add_argument("--no-path", action="store_true", help="do not draw the path")


def run(args) -> int:
    from rcdpr.model import load_problem
    from rcdpr.plots.render import render_problem

    problem = load_problem(args.case)
    out = output_dir(args.out)
    name = problem.name + (f"-config{args.config}" if args.config is not None else "")
    from rcdpr.model.files import output_file
    info = render_problem(problem, output_file(out, f"{name}.png"), config=args.config,
                          path_positions=None if args.no_path else "auto",
                          platform_position=args.position)
    print(info["file"])
    return 0
