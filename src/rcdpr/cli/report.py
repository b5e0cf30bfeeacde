"""``rcdpr report BAG [--out DIR]``: PNG report of an executed task from its rosbag2 bag."""

from __future__ import annotations

import os
import pathlib
import stat

from rcdpr.errors import ProblemError, RcdprError

HELP = ("turn an executor bag into a PNG report (platform and cable speeds / accelerations "
        "against their limits, tensions, lengths, reconfiguration sequence)")


def add_arguments(parser) -> None:
    parser.add_argument("bag", metavar="BAG", help="bag directory written by the executor")
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="output directory (default: the bag's parent directory)")


def plain_line(text: str, limit: int = 200) -> str:
    """The first line of ``text``, at most ``limit`` characters."""
    line = (text.strip().splitlines() or [""])[0]
    return line if len(line) <= limit else line[:limit] + "..."


def check_bag_files(bag: pathlib.Path) -> None:
    """Refuse, naming ``BAG``, a bag directory whose files cannot be read without hanging or a
    crash in the readers: not a directory, no ``.mcap``, a ``.mcap`` or ``metadata.yaml`` that
    is not a regular file (a FIFO would block the reader forever), an empty ``.mcap``, or a
    ``metadata.yaml`` that is not the YAML mapping rosbag2 writes.
    """
    from rcdpr.parsing import read_yaml_file

    if not bag.is_dir():
        raise ProblemError("BAG", f"{str(bag)!r} is not a bag directory")
    files = sorted(bag.glob("*.mcap"))
    if not files:
        raise ProblemError("BAG", f"{str(bag)!r} has no .mcap file")
    meta = bag / "metadata.yaml"
    for f in files + ([meta] if os.path.lexists(meta) else []):
        try:
            st = os.stat(f)
        except OSError as exc:
            raise ProblemError("BAG", f"{str(f)!r}: {exc.strerror or exc}") from None
        if not stat.S_ISREG(st.st_mode):
            raise ProblemError("BAG", f"{str(f)!r} is not a regular file")
        if f.suffix == ".mcap" and st.st_size == 0:
            raise ProblemError("BAG", f"{str(f)!r} is empty")
    if os.path.lexists(meta):
        try:
            info = read_yaml_file(meta, "BAG")
        except ProblemError as exc:
            raise ProblemError("BAG", f"metadata.yaml: {exc.problem}") from None
        if not isinstance(info, dict) or not isinstance(
                info.get("rosbag2_bagfile_information"), dict):
            raise ProblemError("BAG", f"{str(meta)!r} is not rosbag2 metadata (no mapping "
                                      "rosbag2_bagfile_information)")


def run(args) -> int:
    from rcdpr.plots.bag_report import write_report

    bag = pathlib.Path(args.bag)
    check_bag_files(bag)
    try:
        info = write_report(bag, args.out)
    except RcdprError as exc:
        raise ProblemError("BAG", plain_line(str(exc))) from None
    except Exception as exc:  # noqa: BLE001 -- a broken bag fails inside rosbags / struct in
        # many ways (struct.error, KeyError, UnicodeDecodeError, rosbags' own errors): one line
        raise ProblemError("BAG", f"cannot read {str(bag)!r} as an rcdpr bag "
                                  f"({type(exc).__name__}: {plain_line(str(exc))})") from None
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
