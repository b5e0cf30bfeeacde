"""An executor bag laid out for the report: motion, set-points, limits and reconfigurations.

:func:`task_record` decodes what the executor recorded (``rcdpr.execution.bag`` topics) into arrays over
time. Everything beyond the plan is optional, so bags of older executors (no velocities, no
trajectories, no limits, no sequences) still give a record; what is missing is ``None`` / empty
and the report says so.

Read from the bag
-----------------
* ``rcdpr/cable_states`` (JointState): ``position`` = cable length [m] or drum angle [rad]
  (custom data ``rcdpr.joint_kind``), ``velocity`` = its rate, ``effort`` = tension [N].
* ``rcdpr/cable_trajectory`` (JointTrajectory, one per step): points at header stamp +
  ``time_from_start`` with positions, velocities and accelerations.
* ``rcdpr/platform_pose`` (PoseStamped), ``rcdpr/exit_point_changes`` (``ExitPointMove``, one
  per pulley move; older bags: a ``ReconfigurationPlan`` whose last step's changes say which
  pulleys move), ``rcdpr/reconfiguration_done`` (acks).
* custom data (docs/executor.md): ``rcdpr.cable_speed_limit`` [m/s],
  ``rcdpr.cable_accel_limit`` [m/s^2], ``rcdpr.platform_speed_limit`` [m/s],
  ``rcdpr.platform_accel_limit`` [m/s^2], ``rcdpr.joint_kind``, ``rcdpr.drum_radius`` [m],
  ``rcdpr.gearbox_ratio`` [-], and ``rcdpr.sequences``: JSON list, one entry per
  reconfiguration, ``{"step", "order" (0-based cables), "margins" [N], "min_margin",
  "wrench", "supported"}`` (the fields of ``ReconfigurationSequence``).

A ``drum_angle`` joint is the winch input shaft angle (motor side of the gearbox) as
``rcdpr.execution.motion`` defines it, ``theta = rho_R l / r_W``: cable speed = joint velocity x
``drum_radius / gearbox_ratio`` (both from the custom data; without them no cable speed).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from rcdpr.execution.bag import (TOPIC_ACK, TOPIC_JOINTS, TOPIC_PLAN, TOPIC_POSE, TOPIC_REQUEST,
                       TOPIC_TRAJECTORY, BagContents, BagError)

#: custom data key -> TaskRecord.limits key (all SI, see the module docstring).
LIMIT_KEYS = {"rcdpr.cable_speed_limit": "cable_speed", "rcdpr.cable_accel_limit": "cable_accel",
              "rcdpr.platform_speed_limit": "platform_speed",
              "rcdpr.platform_accel_limit": "platform_accel",
              "rcdpr.drum_radius": "drum_radius", "rcdpr.gearbox_ratio": "gearbox_ratio"}


@dataclass
class TaskRecord:
    """An executor bag laid out for plotting (see :func:`task_record`).

    Times are seconds since the first message of the bag. ``n`` joint states, ``m`` cables,
    ``p`` poses.

    Attributes
    ----------
    t_pose : (p,) ; positions : (p, 3) [m]
    t_joint : (n,) ; lengths, tensions : (n, m) [m or rad], [N]
    velocities : (n, m) or None
        ``JointState.velocity`` [m/s or rad/s]; None if never filled.
    cable_speed : (n, m) or None
        Cable speed [m/s]: ``velocities`` converted by ``joint_kind`` (None if not possible).
    trajectory : dict or None
        Points of every JointTrajectory: ``t`` (k,), ``positions``, ``velocities``,
        ``accelerations`` (k, m) (NaN where a point left the field empty), ``step`` (k,).
    limits : dict
        ``cable_speed``, ``cable_accel``, ``platform_speed``, ``platform_accel``,
        ``drum_radius``, ``gearbox_ratio`` (float or None).
    joint_kind : str
        ``"length"`` (default when unrecorded) or ``"drum_angle"``.
    requests : list of dict
        ``t``, ``step``, ``n_changes``, ``cables`` (0-based cables whose pulley moves), and
        ``t_ack`` / ``success`` of the acknowledgement answering it (None if none came).
    sequences : list of dict or None
        ``rcdpr.sequences`` from the custom data, as recorded.
    """

    complete: bool
    outcome: str
    task_id: str
    plan: object
    step_ranges: list
    t_pose: np.ndarray
    positions: np.ndarray
    t_joint: np.ndarray
    lengths: np.ndarray
    tensions: np.ndarray
    velocities: Optional[np.ndarray]
    cable_speed: Optional[np.ndarray]
    trajectory: Optional[dict]
    cable_names: list
    joint_kind: str
    limits: dict
    requests: list
    acks: list
    sequences: Optional[list]
    t0_ns: int
    skipped_joint_states: int = 0
    notes: list = field(default_factory=list)

    @property
    def path_index(self) -> np.ndarray:
        """0-based index of each streamed pose (one pose per streamed set-point)."""
        return np.arange(len(self.t_pose))


def _float(custom: dict, key: str) -> Optional[float]:
    try:
        v = float(custom[key])
    except (KeyError, TypeError, ValueError):
        return None
    return v if np.isfinite(v) and v > 0 else None


def joint_to_cable(joint_kind: str, limits: dict) -> Optional[float]:
    """Cable length per joint unit [m per joint unit].

    1 for ``length``, ``r_W / rho_R`` [m/rad] for ``drum_angle`` (module docstring); None if
    unknown (no drum data, another kind).
    """
    if joint_kind == "length":
        return 1.0
    if joint_kind == "drum_angle" and limits.get("drum_radius") and limits.get("gearbox_ratio"):
        return limits["drum_radius"] / limits["gearbox_ratio"]
    return None


def _seconds(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _rows(seq, m: int) -> np.ndarray:
    """(len(seq), m) float array, NaN rows where an entry does not have ``m`` values."""
    out = np.full((len(seq), m), np.nan)
    for i, v in enumerate(seq):
        if len(v) == m:
            out[i] = v
    return out


def _trajectory(msgs, t0: int, m: int) -> Optional[dict]:
    t, pos, vel, acc, step = [], [], [], [], []
    for k, (msg, d) in enumerate(msgs):
        start = _seconds(d.header.stamp) or msg.timestamp
        for p in d.points:
            t.append((start + _seconds(p.time_from_start) - t0) * 1e-9)
            pos.append(p.positions)
            vel.append(p.velocities)
            acc.append(p.accelerations)
            step.append(k)
    if not t:
        return None
    return {"t": np.array(t), "positions": _rows(pos, m), "velocities": _rows(vel, m),
            "accelerations": _rows(acc, m), "step": np.array(step)}


def _sequences(custom: dict, notes: list) -> Optional[list]:
    raw = custom.get("rcdpr.sequences")
    if raw is None:
        return None
    try:
        seqs = json.loads(raw)
        if not isinstance(seqs, list) or not all(isinstance(s, dict) for s in seqs):
            raise ValueError("not a list of objects")
    except ValueError as exc:
        notes.append(f"rcdpr.sequences unreadable ({exc}); sequence margins not shown")
        return None
    return seqs


def task_record(contents: BagContents) -> TaskRecord:
    """Decode an executor bag (see the module docstring for what is read).

    Raises
    ------
    BagError
        No messages, or no plan (not an executor bag).
    """
    msgs = contents.messages
    if not msgs:
        raise BagError(f"{contents.path}: the bag holds no messages")
    t0 = min(m.timestamp for m in msgs)
    plans = [m.decode() for m in contents.on(TOPIC_PLAN)]
    if not plans:
        raise BagError(f"{contents.path}: no plan on {TOPIC_PLAN}; not an executor bag")
    plan = plans[0]
    custom = contents.custom_data
    notes: list = []

    def rel(m):
        return (m.timestamp - t0) * 1e-9

    poses = contents.on(TOPIC_POSE)
    pos = np.array([[p.position.x, p.position.y, p.position.z]
                    for p in (m.decode().pose for m in poses)]).reshape(-1, 3)
    joints = [(m, m.decode()) for m in contents.on(TOPIC_JOINTS)]
    names = list(joints[0][1].name) if joints else []
    m_c = len(names)
    good = [(m, d) for m, d in joints if len(d.position) == m_c and list(d.name) == names]
    skipped = len(joints) - len(good)
    if skipped:
        notes.append(f"{skipped} joint states with other joint names/sizes skipped")
    lengths = _rows([d.position for _, d in good], m_c)
    tensions = _rows([d.effort for _, d in good], m_c)
    have_vel = any(len(d.velocity) for _, d in good)
    velocities = _rows([d.velocity for _, d in good], m_c) if have_vel else None

    limits = {v: _float(custom, k) for k, v in LIMIT_KEYS.items()}
    kind = str(custom.get("rcdpr.joint_kind", "length"))
    cable_speed, scale = None, joint_to_cable(kind, limits)
    if velocities is not None:
        if scale is not None:
            cable_speed = velocities * scale
        else:
            notes.append(f"joint kind {kind!r} without drum radius and gearbox ratio: cable "
                         f"speed unknown")

    acks = []
    for m in contents.on(TOPIC_ACK):
        a = m.decode()
        acks.append({"t": rel(m), "step": int(a.step), "cable": int(a.cable),
                     "success": bool(a.success), "message": a.message})
    requests = []
    used: set = set()
    req_msgs = contents.on(TOPIC_REQUEST)
    for i, m in enumerate(req_msgs):
        req = _request(m.decode())
        t_next = rel(req_msgs[i + 1]) if i + 1 < len(req_msgs) else np.inf
        ack = next((j for j, a in enumerate(acks) if j not in used and a["step"] == req["step"]
                    and (req["move"] is None or a["cable"] == req["cables"][0])
                    and rel(m) <= a["t"] <= t_next), None)
        if ack is not None:
            used.add(ack)
        requests.append({"t": rel(m), **req,
                         "t_ack": acks[ack]["t"] if ack is not None else None,
                         "success": acks[ack]["success"] if ack is not None else None})
    return TaskRecord(
        complete=contents.complete, outcome=custom.get("rcdpr.outcome", "incomplete"),
        task_id=plan.task_id, plan=plan,
        step_ranges=[(int(s.first_point), int(s.last_point), int(s.configuration.index))
                     for s in plan.steps],
        t_pose=np.array([rel(m) for m in poses]), positions=pos,
        t_joint=np.array([rel(m) for m, _ in good]), lengths=lengths, tensions=tensions,
        velocities=velocities, cable_speed=cable_speed,
        trajectory=_trajectory([(m, m.decode()) for m in contents.on(TOPIC_TRAJECTORY)], t0,
                               m_c),
        cable_names=names, joint_kind=kind, limits=limits, requests=requests, acks=acks,
        sequences=_sequences(custom, notes), t0_ns=t0, skipped_joint_states=skipped,
        notes=notes)


#: ``ExitPointMove.position`` of a request without a move.
NO_CHANGE = 0xFFFFFFFF


def _request(r) -> dict:
    """A request on ``rcdpr/exit_point_changes`` as ``{"step", "n_changes", "cables", "move"}``:
    an ``ExitPointMove`` (``move``: its position in the order, the winch lengths before /
    paid out / after [m], the expected travel time [s], whether the platform was supported;
    None without a move), or the ``ReconfigurationPlan`` of older bags (its last step's
    changes; ``move`` None).
    """
    if hasattr(r, "steps"):
        changes = list(r.steps[-1].changes) if r.steps else []
        return {"step": len(r.steps) - 1, "n_changes": len(changes),
                "cables": [int(c.cable) for c in changes], "move": None}
    if int(r.position) == NO_CHANGE:
        return {"step": int(r.step), "n_changes": 0, "cables": [], "move": None}
    d = r.expected_duration
    return {"step": int(r.step), "n_changes": 1, "cables": [int(r.cable)],
            "move": {"position": int(r.position), "n_moves": int(r.n_moves),
                     "length_before": float(r.length_before),
                     "length_payout": float(r.length_payout),
                     "length_after": float(r.length_after),
                     "expected_duration": d.sec + 1e-9 * d.nanosec,
                     "supported": bool(r.platform_supported)}}


def cable_accelerations(rec: TaskRecord):
    """Cable accelerations [m/s^2] to plot, and where they come from.

    Returns ``(t (k,), acc (k, m), source)`` or ``None``: the accelerations of the recorded
    JointTrajectory points if there are any finite ones, else the mean acceleration between
    consecutive samples of the cable speed stream, ``diff(v) / diff(t)`` at the interval
    midpoints (samples with equal stamps merged first; a mean never exceeds the peak inside
    its interval, so it is above a limit only where the stream is), else None.
    """
    scale = joint_to_cable(rec.joint_kind, rec.limits)
    if scale is None:
        return None
    tr = rec.trajectory
    if tr is not None and np.isfinite(tr["accelerations"]).any():
        return tr["t"], tr["accelerations"] * scale, "rcdpr/cable_trajectory accelerations"
    if rec.cable_speed is None:
        return None
    t, first = np.unique(rec.t_joint, return_index=True)
    if len(t) < 2:
        return None
    v = rec.cable_speed[first]
    return (0.5 * (t[1:] + t[:-1]), np.diff(v, axis=0) / np.diff(t)[:, None],
            "finite differences of JointState.velocity")
