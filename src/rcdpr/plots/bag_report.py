"""PNG report of an executed task from its bag: reconfiguration timeline, cable tensions/lengths.

One figure, three panels:

1. timeline: path index streamed vs time, the reconfiguration handshakes (request ->
   acknowledgement) as shaded spans labelled with the step and its number of exit-point
   changes, failed acknowledgements in red;
2. cable tensions [N] over the path index (one line per cable), step boundaries dashed;
3. cable lengths [m] over the path index.

Written atomically (temporary file in the same directory, then ``os.replace``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rcdpr.atomic import atomic_savefig
from rcdpr.execution.bag import TaskRecord, read_bag, task_record


def plot_task(rec: TaskRecord, path) -> Path:
    """Draw the report of a decoded bag (:func:`rcdpr.execution.bag.task_record`) into ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, (ax0, ax1, ax2) = plt.subplots(3, 1, figsize=(12.5, 10.5), constrained_layout=True)
    status = rec.outcome if rec.complete else "INCOMPLETE (recorder killed)"
    n_changes = sum(len(s.changes) for s in rec.plan.steps)
    fig.suptitle(f"task {rec.task_id!r}: {status} — {len(rec.plan.steps)} steps, "
                 f"{len(rec.plan.steps) - 1} reconfigurations, {n_changes} exit-point changes, "
                 f"{len(rec.t_pose)} of {len(rec.plan.path_poses)} points streamed")

    # 1. timeline
    ax0.plot(rec.t_pose, rec.path_index, ".-", ms=2, lw=0.8, color="tab:blue",
             label="path point streamed")
    acks = {a["step"]: a for a in rec.acks}
    top = max(len(rec.plan.path_poses) - 1, 1)
    for r in rec.requests:
        a = acks.get(r["step"])
        t1 = a["t"] if a else (rec.t_pose[-1] if len(rec.t_pose) else r["t"])
        ok = a is None or a["success"]
        ax0.axvspan(r["t"], t1, color="tab:orange" if ok else "tab:red", alpha=0.3, lw=0)
        ax0.text(r["t"], 0.95 - 0.08 * (r["step"] % 3),
                 f" step {r['step']}: {r['n_changes']} ch." + ("" if a else " (no ack)"),
                 fontsize=7, color="black" if ok else "tab:red",
                 transform=ax0.get_xaxis_transform(), va="top")
        if a is not None and not a["success"]:
            ax0.plot([a["t"]], [0], "x", color="tab:red", ms=10,
                     label=f"failed: {a['message']}"[:60])
    ax0.fill_between([], [], color="tab:orange", alpha=0.3, label="reconfiguring (request -> ack)")
    ax0.set_ylim(-0.02 * top, 1.25 * top)            # whole path (+ room for the labels)
    ax0.set_xlabel("time since the first message [s]")
    ax0.set_ylabel("path index [-]")
    ax0.set_title("timeline of reconfigurations and motion")
    ax0.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7)
    ax0.grid(alpha=0.3)

    # 2./3. tensions and lengths over the path index
    idx = rec.path_index[: len(rec.tensions)]
    for ax, data, unit, title in ((ax1, rec.tensions, "tension [N]", "cable tensions "
                                   "(minimum-norm distribution, weight only; gaps = none exists)"),
                                  (ax2, rec.lengths, "length [m]", "cable lengths")):
        for c in range(data.shape[1] if data.ndim == 2 else 0):
            ax.plot(idx, data[: len(idx), c], lw=1.0, label=rec.cable_names[c])
        for first, _last, cfg in rec.step_ranges[1:]:
            ax.axvline(first - 0.5, color="gray", ls="--", lw=0.8)
        n_p = max(len(rec.plan.path_poses), 1)
        for first, last, cfg in rec.step_ranges:
            if (last - first + 1) >= 0.04 * n_p:           # label steps wide enough to read
                ax.text(first, 1.0, f" C{cfg}", transform=ax.get_xaxis_transform(),
                        fontsize=7, va="top", color="gray")
        ax.set_xlim(-0.5, max(len(rec.plan.path_poses) - 0.5, 0.5))
        ax.set_xlabel("path index [-]")
        ax.set_ylabel(unit)
        ax.set_title(title)
        ax.grid(alpha=0.3)
        if data.size:
            ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7)
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)
    return path


def write_report(bag_path, out_dir=None) -> dict:
    """Read a bag and write ``<out_dir>/<bag name>-report.png``; returns paths and a summary.

    Parameters
    ----------
    bag_path : path-like
        A bag directory written by the executor (complete or incomplete).
    out_dir : path-like, optional
        Default: the bag's parent directory.
    """
    contents = read_bag(bag_path)
    rec = task_record(contents)
    out = Path(out_dir) if out_dir is not None else Path(bag_path).resolve().parent
    out.mkdir(parents=True, exist_ok=True)
    png = plot_task(rec, out / f"{Path(bag_path).resolve().name}-report.png")
    finite = np.isfinite(rec.tensions)
    return {"png": png, "complete": rec.complete, "outcome": rec.outcome,
            "task_id": rec.task_id, "steps": len(rec.plan.steps),
            "points_streamed": int(len(rec.t_pose)),
            "acks": len(rec.acks), "requests": len(rec.requests),
            "max_tension": float(rec.tensions[finite].max()) if finite.any() else None}
