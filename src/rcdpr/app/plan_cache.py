"""Stored plans: a repeat request is answered without the map, planning or the check.

The persistent plan store of :class:`rcdpr.app.planning.PlanningService` (``plan_cache``),
the one flow behind ``rcdpr plan CASE`` and the planner node.

A plan is a deterministic function of the problem, the map settings, the planning settings,
the verification's sampling and the code. :func:`plan_key` is the SHA-256 of exactly that:

* ``problem.canonical()`` -- robot, layout (every configuration), task, environment (meshes by
  the hash of their bytes) and the path spec, i.e. everything the map key
  (:func:`rcdpr.mapping.key.map_key`) hashes, since the discretized path it also hashes is
  computed from the path spec and the task rotation by the code -- and the map settings;
* every field of the :class:`~rcdpr.planning.settings.PlanSettings` and ``--verify-refine``;
* a hash of every source file of the installed ``rcdpr`` package (:func:`source_digest`: any
  edit of the kernels, the path discretization, the planners, the verification, the sequencing
  or this command's output invalidates every stored plan), the Python version and the versions
  of the libraries the numbers come from (:data:`LIBRARIES`: the cover ILP of scipy's HiGHS, the
  numba kernels, the matching of networkx, the meshes' distances).

The key needs no path discretization and no map: a hit costs the problem's loading and one
small file. An entry ``<map store>/plans/<plan key>.json`` holds the plan dictionary (as
``plan.json`` writes it, with the verification and the reconfiguration sequences), the text
printed for it (``rcdpr plan``: the steps table and the check) and the map key it was planned
on. It is written atomically,
only for a plan without a violation between the points, and carries the SHA-256 of its
content; an entry whose key, format or digest do not match is ignored and replaced (never
served). ``--no-cache`` neither reads nor writes these entries, like the map store. With
``--out``, ``rcdpr plan`` serves an entry only when the directory already holds its files
(``plan.json`` equal to the entry's plan, ``plan.yaml``, a newer ``plan.png``); otherwise it
plans again, since drawing the PNG needs the map.

The entries live next to the maps of :class:`rcdpr.mapping.store.MapStore` (the store's
``keys()`` lists only ``<key>.h5`` files, so the ``plans/`` folder is invisible to it).
"""

from __future__ import annotations

import datetime
import functools
import hashlib
import json
import pathlib
import sys
from dataclasses import asdict
from typing import Optional

import numpy as np

import rcdpr
from rcdpr.atomic import atomic_write_text

__all__ = ["FORMAT", "LIBRARIES", "library_versions", "source_digest", "plan_key", "PlanCache",
           "format_plan", "plan_text"]

#: Layout of an entry; part of the key and of every entry, checked on read.
FORMAT = "rcdpr-plan-cache/1"

#: Distributions whose versions are part of the key (numpy's comes from the module).
LIBRARIES = ("scipy", "numba", "networkx", "trimesh", "python-fcl")


def library_versions() -> dict:
    """``{distribution: version}`` of numpy and :data:`LIBRARIES` (None if not installed)."""
    from importlib.metadata import PackageNotFoundError, version

    out = {"numpy": np.__version__}
    for name in LIBRARIES:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


@functools.lru_cache(maxsize=None)
def source_digest() -> str:
    """SHA-256 over the path and content of every ``.py`` file of the ``rcdpr`` package."""
    root = pathlib.Path(rcdpr.__file__).resolve().parent
    h = hashlib.sha256()
    for f in sorted(root.rglob("*.py")):
        h.update(f.relative_to(root).as_posix().encode() + b"\0")
        h.update(hashlib.sha256(f.read_bytes()).digest())
    return h.hexdigest()


def plan_key(problem, map_settings, settings, verify_refine: int) -> str:
    """Key of the plan of ``problem`` [64 hex digits].

    Parameters
    ----------
    problem : rcdpr.model.Problem
    map_settings : rcdpr.mapping.key.MapSettings
        The settings of the map it is planned on.
    settings : rcdpr.planning.settings.PlanSettings
    verify_refine : int
        Samples per interval of the verification between the points.
    """
    from rcdpr.mapping.key import content_hash, jsonable

    return content_hash({"format": FORMAT, "problem": jsonable(problem.canonical()),
                         "map_settings": jsonable(map_settings.as_dict()),
                         "settings": asdict(settings), "verify_refine": int(verify_refine),
                         "source": source_digest(), "libraries": library_versions(),
                         "python": sys.version.split()[0]})


def _digest(content: dict) -> str:
    from rcdpr.mapping.key import content_hash

    return content_hash(content, allow_nan=True)


class PlanCache:
    """The ``plans/`` folder of a map store directory ``root``."""

    def __init__(self, root):
        self.dir = pathlib.Path(root).expanduser() / "plans"

    def file_for(self, key: str) -> pathlib.Path:
        return self.dir / f"{key}.json"

    def load(self, key: str) -> Optional[dict]:
        """The entry of ``key``: ``plan``, ``text``, ``map_key``, ``written``; None if invalid."""
        try:
            entry = json.loads(self.file_for(key).read_text(encoding="utf-8"))
            content = entry["content"]
            ok = (entry.get("format") == FORMAT and entry.get("key") == key
                  and entry.get("sha256") == _digest(content)
                  and isinstance(content.get("plan"), dict) and isinstance(content.get("text"), str)
                  and isinstance(content.get("map_key"), str))
        except (OSError, ValueError, KeyError, TypeError, AttributeError):
            return None
        return content if ok else None

    def save(self, key: str, plan: dict, text: str, map_key: str) -> pathlib.Path:
        """Store ``plan`` (JSON values), its printed ``text`` and its ``map_key`` (atomic)."""
        written = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
        content = {"plan": plan, "text": text, "map_key": map_key, "written": written}
        self.dir.mkdir(parents=True, exist_ok=True)
        path = self.file_for(key)
        atomic_write_text(path, json.dumps({"format": FORMAT, "key": key,
                                            "sha256": _digest(content), "content": content}))
        return path

    def try_save(self, key: str, plan: dict, text: str, map_key: str,
                 warn=None) -> Optional[pathlib.Path]:
        """:meth:`save`, or None and one line to ``warn`` (default: stderr) if the store cannot
        be written.
        """
        try:
            return self.save(key, plan, text, map_key)
        except OSError as exc:
            line = f"plan cache: not written ({self.file_for(key)}: {exc.strerror or exc})"
            if warn is None:
                print(line, file=sys.stderr)
            else:
                warn(line)
            return None


def format_plan(plan) -> str:
    """Human-readable steps table and the five costs (Table 2 layout)."""
    lines = [f"planner {plan.planner}, objective {plan.objective}"
             + (f", budget {plan.budget} {plan.budget_kind}" if plan.budget is not None else "")]
    if plan.graph:
        g = plan.graph
        lines.append(f"graph: {g['n_nodes']} nodes, {g['n_arcs']} arcs (with N0, Ne)")
    s = plan.selection
    if s:
        lines.append(f"selection: n_C'={s['n_filtered']} filtered, n_d={s['n_dominant']} dominant "
                     f"({s['n_dominant_classes']} distinct maps), n_m={s['n_m']}, "
                     f"{s['n_covers']} covers using {s['n_cover_configs']} configurations "
                     f"(per class of identical maps: {s['n_covers_per_class']} using "
                     f"{s['n_cover_classes']})")
    lines.append(f"{'step':>4} {'points':>17} {'config':>7}  changes  parameters"
                 "   (0-based indices, as in the plan JSON)")
    for n, st in enumerate(plan.steps):
        ch = "-" if st.changes is None else str(len(st.changes))
        par = "" if not st.parameters else ", ".join(f"{k}={v:g}"
                                                     for k, v in st.parameters.items())
        lines.append(f"{n:>4} {st.first:>8}-{st.last:<8} "
                     f"C{st.config:<6} {ch:>7}  {par}")
    from rcdpr.planning.costs import REPORTED_COSTS, reported_costs

    c = reported_costs(plan.costs)
    names = [(name, unit) for name, _, _, unit in REPORTED_COSTS if name in c]
    lines.append("  ".join(f"{name} [{unit}]" + (" (maximized)" if name == "mu2" else "")
                           for name, unit in names))
    lines.append("  ".join("n/a" if c[name] is None else
                           str(c[name]) if name == "mu1" else f"{c[name]:.4g}"
                           for name, _ in names))
    if plan.tradeoff:
        key = plan.objective if plan.objective in plan.tradeoff[0] else "objective_value"
        lines.append(f"trade-off ({key} vs budget): " + ", ".join(
            f"R={t['budget']}: {t[key]:.6g}" for t in plan.tradeoff))
    return "\n".join(lines)


def plan_text(plan, check) -> str:
    """The text stored with a checked plan, what ``rcdpr plan`` prints for it: the steps
    table and costs (:func:`format_plan`), then the check (``PlanCheck.format``).
    """
    return format_plan(plan) + "\n" + check.format()
