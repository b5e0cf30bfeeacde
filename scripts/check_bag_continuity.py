#!/usr/bin/env python3
"""Continuity of an executor bag, read with stock rosbags only (no rcdpr code on the read path).

    scripts/check_bag_continuity.py BAG [--msg-dir rcdpr_msgs/msg] [--json]

Reads ``/rcdpr/cable_states`` (JointState), ``/rcdpr/platform_pose``,
``/rcdpr/exit_point_changes`` (ExitPointMove) and ``/rcdpr/reconfiguration_done`` with
``rosbags.highlevel.AnyReader`` (types from the definitions embedded in the bag, the
``rcdpr_msgs`` ``.msg`` files registered the stock way with ``get_types_from_msg`` as a check)
and reports:

* the largest change of any cable set-point between two consecutive joint states [m] against
  ``v_max x 2 ticks + 1 mm`` (``v_max`` = custom data ``rcdpr.cable_speed_limit``, the tick =
  the median interval of the stamps);
* for every pulley move, where the platform was from its request to its acknowledgement (the
  pulley travel): the largest distance of the streamed poses from the pose at the request, and
  whether the request said the platform was supported.

Exit status 0 when the set-points are continuous, 1 otherwise. Units: m, s.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def read(bag, msg_dir=None) -> dict:
    """The quantities of the module docstring as a dictionary."""
    import yaml
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    jazzy = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for f in sorted(Path(msg_dir or ROOT / "rcdpr_msgs" / "msg").glob("*.msg")):
        types.update(get_types_from_msg(f.read_text(), f"rcdpr_msgs/msg/{f.stem}"))
    jazzy.register(types)
    meta = yaml.safe_load((Path(bag) / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    v_max = float(meta["custom_data"]["rcdpr.cable_speed_limit"])
    t_js, L, t_pose, pos, moves, acks = [], [], [], [], [], []
    with AnyReader([Path(bag)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        for conn, t, raw in r.messages():
            m = r.deserialize(raw, conn.msgtype)
            jazzy.deserialize_cdr(raw, conn.msgtype)             # the stock .msg types too
            if conn.topic.endswith("/rcdpr/cable_states"):
                t_js.append(t)
                L.append(np.asarray(m.position, float))
            elif conn.topic.endswith("/rcdpr/platform_pose"):
                p = m.pose.position
                t_pose.append(t)
                pos.append((p.x, p.y, p.z))
            elif conn.topic.endswith("/rcdpr/exit_point_changes") and m.position != 0xFFFFFFFF:
                moves.append((t, int(m.step), int(m.cable), bool(m.platform_supported)))
            elif conn.topic.endswith("/rcdpr/reconfiguration_done"):
                acks.append((t, int(m.step), int(m.cable)))
    t_js, L = np.array(t_js) * 1e-9, np.array(L)
    t_pose, pos = np.array(t_pose) * 1e-9, np.array(pos)
    tick = float(np.median(np.diff(t_js))) if len(t_js) > 1 else float("nan")
    steps = np.abs(np.diff(L, axis=0)) if len(L) > 1 else np.zeros((0, 1))
    worst = np.unravel_index(int(np.argmax(steps)), steps.shape) if steps.size else (0, 0)
    bound = v_max * 2 * tick + 1e-3
    out_moves = []
    for t, step, cable, supported in moves:
        t1 = next((a[0] for a in acks if a[0] >= t and a[1:] == (step, cable)), None)
        t = t * 1e-9
        i0 = max(int(np.searchsorted(t_pose, t, side="right")) - 1, 0)
        sel = (t_pose >= t) & (t_pose <= (t1 * 1e-9 if t1 is not None else t_pose[-1]))
        at = pos[i0]
        moved = float(np.linalg.norm(pos[sel] - at, axis=1).max()) if sel.any() else 0.0
        out_moves.append({"step": step, "cable": cable, "supported": supported,
                          "platform": [round(float(x), 6) for x in at],
                          "platform_moved_during_travel_m": moved})
    return {"joint_states": int(len(L)), "tick_s": tick, "cable_speed_limit": v_max,
            "max_step_m": float(steps.max()) if steps.size else 0.0,
            "max_step_cable": int(worst[1]), "bound_m": bound,
            "continuous": bool(steps.size == 0 or steps.max() <= bound), "moves": out_moves}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("bag")
    ap.add_argument("--msg-dir", default=None, help="rcdpr_msgs .msg files (default: checkout)")
    ap.add_argument("--json", action="store_true", help="print the result as JSON")
    a = ap.parse_args(argv)
    res = read(a.bag, a.msg_dir)
    if a.json:
        print(json.dumps(res, indent=1))
    else:
        sup = [m for m in res["moves"] if m["supported"]]
        print(f"{res['joint_states']} set-points, tick {res['tick_s'] * 1e3:.2f} ms: largest "
              f"step {res['max_step_m'] * 1e3:.2f} mm (cable {res['max_step_cable']}), bound "
              f"v_max x 2 ticks + 1 mm = {res['bound_m'] * 1e3:.2f} mm: "
              f"{'continuous' if res['continuous'] else 'NOT continuous'}; {len(res['moves'])} "
              f"pulley moves, {len(sup)} with the platform supported at "
              f"{sorted({tuple(m['platform']) for m in sup})}, platform motion during a pulley "
              f"travel at most {max((m['platform_moved_during_travel_m'] for m in res['moves']), default=0.0):.3g} m")
    return 0 if res["continuous"] else 1


if __name__ == "__main__":
    sys.exit(main())
