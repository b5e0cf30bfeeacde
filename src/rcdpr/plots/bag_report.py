"""PNG report of an executed task from its bag: motion against the limits, reconfigurations.

One figure, six panels over the time since the first message, reconfiguration spans shaded
in every panel: per pulley move (``ExitPointMove``) the winch pay-out before the request, the
pulley travel from request to acknowledgement and the take-up after it (the ramp durations from
the recorded lengths and limits, :func:`rcdpr.execution.pulley_move.winch_ramp`); older bags:
request -> acknowledgement:

1. platform speed [m/s] (finite differences of the streamed poses) and its limit — the
   platform is at rest during every reconfiguration;
2. cable lengths [m] (or drum angles [rad]), the pay-out / take-up ramps of each move shaded
   and labelled with the moving cable;
3. cable tensions [N];
4. cable speeds [m/s] (``JointState.velocity``) with the ``+-`` speed limit;
5. cable accelerations [m/s^2] (from the recorded JointTrajectory, else finite differences
   of the speeds; the title says which) with the ``+-`` acceleration limit;
6. the reconfiguration sequence: for every pulley move, a bar on its cable's row from request to
   acknowledgement, labelled with the intermediate capacity margin [N] when the executor
   recorded the sequence (``rcdpr.sequences``), steps that need the platform supported in red.

Each panel is drawn by its own function, which returns the artists it made (limit lines carry
``gid="limit"``, cable lines ``gid="cable"``), so the tests check them per plot. Anything the bag
does not hold (older executors) leaves its panel with a note instead of failing. Written
atomically (temporary file in the same directory, then ``os.replace``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rcdpr.atomic import atomic_savefig
from rcdpr.execution.bag import read_bag
from rcdpr.execution.task_record import (TaskRecord, cable_accelerations, joint_to_cable,
                                         task_record)


def _note(ax, text: str) -> None:
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", fontsize=9,
            color="gray")


def move_phases(rec: TaskRecord, r: dict) -> list:
    """``[(t0, t1, phase)]`` [s] of one request: ``payout`` (before the request), ``travel``
    (request -> ack, or to the end of the record without an ack) and ``takeup`` (after the
    ack) for an ``ExitPointMove`` with the limits recorded, else only the request span.
    """
    from rcdpr.execution.pulley_move import winch_ramp

    t1 = r["t_ack"] if r["t_ack"] is not None else (
        rec.t_joint[-1] if len(rec.t_joint) else r["t"])
    out = [(r["t"], max(t1, r["t"]), "travel")]
    mv, v, a = r.get("move"), rec.limits.get("cable_speed"), rec.limits.get("cable_accel")
    if mv is not None and v and a:
        pay = winch_ramp(mv["length_before"], mv["length_payout"], v, a).duration
        out.insert(0, (r["t"] - pay, r["t"], "payout"))
        if r["t_ack"] is not None and r["success"] is not False:
            take = winch_ramp(mv["length_payout"], mv["length_after"], v, a).duration
            out.append((t1, t1 + take, "takeup"))
    return out


#: colour of each phase of a pulley move
PHASE_COLOURS = {"payout": "tab:purple", "travel": "tab:orange", "takeup": "tab:purple"}


def _spans(ax, rec: TaskRecord, labels: bool = False, ramps: bool = False) -> list:
    """Shade every pulley move (failed ones red); label each step once; ``ramps``: also name
    the moving cable on its pay-out and take-up spans.
    """
    out = []
    changes: dict = {}
    for r in rec.requests:
        changes[r["step"]] = changes.get(r["step"], 0) + r["n_changes"]
    for r in rec.requests:
        ok = r["success"] is not False
        for t0, t1, phase in move_phases(rec, r):
            span = ax.axvspan(t0, t1, color=PHASE_COLOURS[phase] if ok else "tab:red",
                              alpha=0.25 if phase == "travel" else 0.15, lw=0)
            span.set_gid(phase)
            out.append(span)
            if ramps and phase != "travel" and r["cables"]:
                ax.text(0.5 * (t0 + t1), 0.02, f"{'out' if phase == 'payout' else 'in'} "
                        f"{r['cables'][0]}", fontsize=5, ha="center", color="tab:purple",
                        transform=ax.get_xaxis_transform())
        n = changes.pop(r["step"], None)                  # None: step already labelled
        if labels and n is not None:
            ax.text(r["t"], 0.97 - 0.09 * (r["step"] % 3),
                    f" step {r['step']}: {n} ch." + ("" if r["t_ack"] is not None else
                                                     " (no ack)"),
                    fontsize=7, color="black" if ok else "tab:red",
                    transform=ax.get_xaxis_transform(), va="top")
    return out


def _cable_lines(ax, t, data, names) -> list:
    lines = []
    for c in range(data.shape[1] if data.ndim == 2 else 0):
        (ln,) = ax.plot(t, data[:, c], lw=1.0, label=names[c] if c < len(names) else f"{c}")
        ln.set_gid("cable")
        lines.append(ln)
    return lines


def _limit_lines(ax, limit, what: str) -> list:
    if limit is None:
        return []
    out = []
    for sign in (1.0, -1.0):
        ln = ax.axhline(sign * limit, color="black", ls="--", lw=1.0,
                        label=f"{what} limit +-{limit:.3g}" if sign > 0 else None)
        ln.set_gid("limit")
        out.append(ln)
    return out


def _legend(ax) -> None:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7)


def plot_platform_speed(ax, rec: TaskRecord) -> dict:
    """Panel 1: platform speed from the streamed poses, its limit, the reconfigurations."""
    out = {"spans": _spans(ax, rec, labels=True), "lines": [], "limits": []}
    if len(rec.t_pose) >= 2:
        t, first = np.unique(rec.t_pose, return_index=True)
        if len(t) >= 2:
            # mean speed between consecutive poses (never above the peak in the interval)
            v = np.linalg.norm(np.diff(rec.positions[first], axis=0), axis=1) / np.diff(t)
            out["lines"] = ax.plot(0.5 * (t[1:] + t[:-1]), v, lw=1.0, color="tab:blue",
                                   label="|platform velocity| (mean between poses)")
    else:
        _note(ax, "fewer than 2 poses streamed")
    lim = rec.limits.get("platform_speed")
    if lim is not None:
        ln = ax.axhline(lim, color="black", ls="--", lw=1.0, label=f"limit {lim:.3g} m/s")
        ln.set_gid("limit")
        out["limits"] = [ln]
    ax.fill_between([], [], color="tab:orange", alpha=0.25, label="pulley travel (request -> ack)")
    ax.fill_between([], [], color="tab:purple", alpha=0.15,
                    label="winch pay-out / take-up of the moving cable")
    ax.set_ylabel("platform speed [m/s]")
    ax.set_title("platform speed (finite differences of rcdpr/platform_pose) and reconfigurations")
    _legend(ax)
    return out


def plot_cable_series(ax, rec: TaskRecord, data, unit: str, title: str,
                      ramps: bool = False) -> dict:
    """Panels 2/3: one line per cable over time (``ramps``: the moving cable named on its
    pay-out / take-up spans).
    """
    out = {"spans": _spans(ax, rec, ramps=ramps), "lines": _cable_lines(ax, rec.t_joint, data,
                                                                        rec.cable_names)}
    if not out["lines"]:
        _note(ax, "no joint states recorded")
    ax.set_ylabel(unit)
    ax.set_title(title)
    _legend(ax)
    return out


def plot_cable_speeds(ax, rec: TaskRecord) -> dict:
    """Panel 4: cable speeds (JointState.velocity) against the speed limit."""
    out = {"spans": _spans(ax, rec), "lines": [], "limits": []}
    if rec.cable_speed is None:
        _note(ax, "no cable velocities recorded (JointState.velocity empty)"
              if rec.velocities is None else "; ".join(rec.notes))
    else:
        out["lines"] = _cable_lines(ax, rec.t_joint, rec.cable_speed, rec.cable_names)
    out["limits"] = _limit_lines(ax, rec.limits.get("cable_speed"), "speed")
    ax.set_ylabel("cable speed [m/s]")
    ax.set_title("cable speeds (rcdpr/cable_states velocity)"
                 + ("" if out["limits"] else " — no limit recorded"))
    _legend(ax)
    return out


def plot_cable_accels(ax, rec: TaskRecord) -> dict:
    """Panel 5: cable accelerations against the acceleration limit, source in the title."""
    out = {"spans": _spans(ax, rec), "lines": [], "limits": [], "source": None}
    acc = cable_accelerations(rec)
    if acc is None:
        _note(ax, "no cable accelerations: neither trajectories nor velocities recorded")
    else:
        t, a, out["source"] = acc
        out["lines"] = _cable_lines(ax, t, a, rec.cable_names)
    out["limits"] = _limit_lines(ax, rec.limits.get("cable_accel"), "acceleration")
    ax.set_ylabel("cable acceleration [m/s²]")
    ax.set_title(f"cable accelerations ({out['source'] or 'not recorded'})"
                 + ("" if out["limits"] else " — no limit recorded"))
    _legend(ax)
    return out


def plot_sequence(ax, rec: TaskRecord) -> dict:
    """Panel 6: which pulley moved when (bars per cable row), intermediate margins if known."""
    out = {"bars": [], "labels": []}
    seqs = {int(s.get("step", -1)): s for s in (rec.sequences or [])}
    m = max(len(rec.cable_names), 1 + max((c for r in rec.requests for c in r["cables"]),
                                          default=-1))
    for r in rec.requests:
        if not r["cables"]:
            continue
        t1 = r["t_ack"] if r["t_ack"] is not None else r["t"]
        seq = seqs.get(r["step"])
        for c in r["cables"]:
            failed = r["success"] is False
            bar = ax.barh(c, max(t1 - r["t"], 1e-3), left=r["t"], height=0.7,
                          color="tab:red" if failed else "tab:green", alpha=0.8)
            out["bars"].append(bar)
            margin = None
            if seq is not None and c in list(seq.get("order", [])):
                i = list(seq["order"]).index(c)
                margins = seq.get("margins") or []
                margin = margins[i] if i < len(margins) else None
            if margin is not None:
                out["labels"].append(ax.text(t1, c, f" {float(margin):.0f} N", fontsize=6,
                                             va="center"))
    for step, seq in seqs.items():
        ts = [r["t"] for r in rec.requests if r["step"] == step]
        if ts and seq.get("supported"):
            out["labels"].append(ax.text(min(ts), m - 0.3, f"step {step}: platform must be "
                                         "supported", color="tab:red", fontsize=7))
    if not out["bars"]:
        _note(ax, "no exit-point changes recorded")
    ax.set_ylim(-0.6, m - 0.4 + 0.8)
    ax.set_yticks(range(m))
    ax.set_yticklabels(rec.cable_names[:m] if len(rec.cable_names) >= m
                       else [f"cable {c + 1}" for c in range(m)], fontsize=7)
    ax.set_ylabel("pulley moved")
    ax.set_title("reconfiguration sequence (request -> ack per move)" + (
        ", label = capacity margin of the intermediate state [N]" if seqs
        else " — no sequence margins recorded"))
    return out


def plot_task(rec: TaskRecord, path) -> Path:
    """Draw the report of a decoded bag (:func:`task_record`) into ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(6, 1, figsize=(12.5, 20.0), constrained_layout=True, sharex=True)
    status = rec.outcome if rec.complete else "INCOMPLETE (recorder killed)"
    n_changes = sum(len(s.changes) for s in rec.plan.steps)
    run = (rec.t_joint[-1] - rec.t_joint[0]) if len(rec.t_joint) > 1 else 0.0
    fig.suptitle(f"task {rec.task_id!r}: {status} — {len(rec.plan.steps)} steps, "
                 f"{len(rec.plan.steps) - 1} reconfigurations, {n_changes} exit-point changes, "
                 f"{len(rec.t_pose)} poses streamed over {run:.2f} s")
    plot_platform_speed(axes[0], rec)
    unit = "drum angle [rad]" if rec.joint_kind == "drum_angle" else "length [m]"
    plot_cable_series(axes[1], rec, rec.lengths, unit, "cable set-points (position); shaded: "
                      "pay-out (out c) / pulley travel / take-up (in c) of each move",
                      ramps=True)
    plot_cable_series(axes[2], rec, rec.tensions, "tension [N]",
                      "cable tensions (effort; gaps = no distribution exists)")
    plot_cable_speeds(axes[3], rec)
    plot_cable_accels(axes[4], rec)
    plot_sequence(axes[5], rec)
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time since the first message [s]")
    atomic_savefig(fig, path, dpi=100)
    plt.close(fig)
    return path


def limit_excess(rec: TaskRecord) -> dict:
    """Largest |cable speed| [m/s] and |acceleration| [m/s^2] and their ratio to the limit."""
    out = {}
    acc = cable_accelerations(rec)
    for name, data, lim in (("cable_speed", rec.cable_speed, rec.limits.get("cable_speed")),
                            ("cable_accel", None if acc is None else acc[1],
                             rec.limits.get("cable_accel"))):
        vals = np.abs(data[np.isfinite(data)]) if data is not None else np.zeros(0)
        peak = float(vals.max()) if vals.size else None
        out[f"max_{name}"] = peak
        out[f"max_{name}_over_limit"] = (peak / lim) if (peak is not None and lim) else None
    return out


def check_setpoints(rec: TaskRecord):
    """The winch driver's per-tick check run offline on the recorded stream.

    :class:`rcdpr.execution.setpoint_check.SetpointChecker` over the joint states (bag
    timestamps = header stamps) and the trajectory points, the differences restarting at every
    request, against the recorded limits. Returns its :class:`SetpointStats`, or None when the
    bag has no limits or its joints cannot be converted to cable lengths.
    """
    from rcdpr.execution.setpoint_check import SetpointChecker

    v_lim, a_lim = rec.limits.get("cable_speed"), rec.limits.get("cable_accel")
    if v_lim is None or a_lim is None:
        return None
    scale = joint_to_cable(rec.joint_kind, rec.limits)
    if scale is None:
        return None
    chk = SetpointChecker(v_lim, a_lim)
    t_req = np.array(sorted(r["t"] for r in rec.requests))
    segment = np.searchsorted(t_req, rec.t_joint, side="right")
    for k in range(len(rec.t_joint)):
        vel = None if rec.velocities is None else rec.velocities[k] * scale
        eff = rec.tensions[k]               # all NaN: effort empty (a winch ramp of a move)
        chk.tick(rec.t_joint[k], rec.lengths[k] * scale, vel,
                 None if np.isnan(eff).all() else eff, segment=int(segment[k]))
    tr = rec.trajectory
    if tr is not None:
        for step in np.unique(tr["step"]):
            sel = tr["step"] == step
            chk.trajectory(tr["t"][sel], tr["positions"][sel] * scale,
                           tr["velocities"][sel] * scale, tr["accelerations"][sel] * scale)
    return chk.stats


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
            "max_tension": float(rec.tensions[finite].max()) if finite.any() else None,
            **limit_excess(rec), "setpoint_check": check_setpoints(rec),
            "notes": list(rec.notes)}
