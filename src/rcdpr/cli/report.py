"""``rcdpr report BAG [--out DIR]``: PNG report of an executed task from its rosbag2 bag."""

from __future__ import annotations

import pathlib

from rcdpr.errors import ProblemError

HELP = ("turn an executor bag into a PNG report (platform and cable speeds / accelerations "
        "against their limits, tensions, lengths, reconfiguration sequence)")


def add_arguments(parser) -> None:
    parser.add_argument("bag", metavar="BAG", help="bag directory written by the executor")
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="output directory (default: the bag's parent directory)")


def run(args) -> int:
    from rcdpr.plots.bag_report import write_report

    bag = pathlib.Path(args.bag)
    if not bag.is_dir():
        raise ProblemError("BAG", f"{str(bag)!r} is not a bag directory")
    info = write_report(bag, args.out)
    state = info["outcome"] if info["complete"] else "incomplete"
    print(f"{info['png']}  (task {info['task_id']!r}: {state}, {info['steps']} steps, "
          f"{info['points_streamed']} points, {info['acks']} acknowledgements)")
    for key, unit in (("cable_speed", "m/s"), ("cable_accel", "m/s^2")):
        peak, ratio = info[f"max_{key}"], info[f"max_{key}_over_limit"]
        if peak is not None:
            print(f"  max |{key}| {peak:.4g} {unit}"
                  + (f" = {ratio:.3f} x limit" if ratio is not None else " (no limit recorded)"))
    chk = info["setpoint_check"]
    if chk is not None:
        print(f"  set-point check (as the winch driver): {chk.line()}")
        if chk.first_violation:
            print(f"  first violation: {chk.first_violation}")
    for note in info["notes"]:
        print(f"  note: {note}")
    return 0
