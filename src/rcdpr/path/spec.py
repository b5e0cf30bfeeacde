"""Path specification (paper §3.4): via points, segments, orientation overrides, spacing."""

from __future__ import annotations

import math
import os
import pathlib
from typing import Annotated, Any, Literal

import numpy as np
import pydantic
from pydantic import BaseModel, ConfigDict, Field

from rcdpr import admission
from rcdpr.errors import PathError, ProblemError
from rcdpr.parsing import NOT_BOOL, Integer, Number, read_yaml_file

#: Two via points closer than this [m] are considered coincident.
COINCIDENT_TOL = 1e-9


class OrientationOverride(BaseModel):
    """Platform orientation on one segment (overrides the task's constant rotation).

    ``rpy`` = (roll, pitch, yaw) [rad], fixed axes x-y-z (REP-103): R = Rz(yaw) Ry(pitch) Rx(roll).
    """

    model_config = ConfigDict(extra="forbid")
    segment: tuple[str, str]
    rpy: tuple[Number, Number, Number]

    @pydantic.field_validator("rpy")
    @classmethod
    def _finite(cls, v):
        if not all(math.isfinite(x) for x in v):
            raise ValueError(f"must be finite, got {list(v)}")
        return v


class PathSpec(BaseModel):
    """The ``path:`` section of a problem (paper §3.4).

    Fields
    ------
    via_points : {name: [x, y, z]}
        Via points N_k in the base frame [m], finite, pairwise distinct.
    segments : [[name_a, name_b], ...]
        Undirected segments to cover (each exactly once at least). A segment given twice (in
        either direction) is an error: the postman adds the repeats that are needed itself.
    start : str or None
        Via point where the route starts (default: chosen by the optimizer, ties broken by
        declaration order).
    closed : bool or None
        True: Eulerian cycle (back to the start); False: open Eulerian path; None: whichever is
        shorter (the cycle on a tie).
    n_points : int or None
        Number n_P of discretized poses (including the first and the last). Exactly one of
        ``n_points`` and ``spacing`` is given.
    spacing : float or None
        Maximum distance [m] between consecutive poses; n_P follows.
    orientations : list of {segment: [a, b], rpy: [r, p, y]} or None
        Per-segment platform orientation [rad]; repeats of that segment use it too.
    supplementary : "repeat" or "straight"
        How the postman makes the graph Eulerian: ``repeat`` (default) traverses existing
        segments again along shortest paths of the segment graph (stays on the user's
        segments, safe near obstacles); ``straight`` adds straight lines between via points
        (shorter, but they may cross the structure: only on the user's explicit request).
    route : int
        Which of the optimal routes (0-based, deterministic order; see ``Path.route_options``).
    """

    model_config = ConfigDict(extra="forbid")

    via_points: dict[str, tuple[Number, Number, Number]]
    segments: list[tuple[str, str]]
    start: str | None = None
    closed: bool | None = None
    n_points: Integer | None = Field(default=None)
    spacing: Number | None = Field(default=None)
    orientations: list[OrientationOverride] | None = None
    supplementary: Literal["repeat", "straight"] = "repeat"
    route: Annotated[int, Field(ge=0), NOT_BOOL] = 0

    @pydantic.model_validator(mode="before")
    @classmethod
    def _bounded(cls, data):
        # counts first, before pydantic validates every entry (admission control)
        if isinstance(data, dict):
            for name, limit, what in (("via_points", admission.MAX_VIA_POINTS, "via points"),
                                      ("segments", admission.MAX_SEGMENTS, "segments")):
                if hasattr(data.get(name), "__len__"):
                    try:
                        admission.check_count(name, len(data[name]), limit, what)
                    except admission.AdmissionError as exc:
                        raise PathError(exc.field, exc.problem) from None
        return data

    @pydantic.model_validator(mode="after")
    def _check(self):
        # Raised as PathError (a ValueError): pydantic wraps it in a ValidationError whose
        # ctx["error"] is this PathError; PathSpec.parse() unwraps it again.
        self.check()
        return self

    # -- validation -------------------------------------------------------------------
    def check(self) -> None:
        """Semantic checks; raise :class:`PathError` with the field relative to ``path``."""
        names = list(self.via_points)
        if not names:
            raise PathError("via_points", "at least two via points are needed")
        xyz = np.array([self.via_points[n] for n in names], dtype=float).reshape(-1, 3)
        for k, n in enumerate(names):
            if not np.all(np.isfinite(xyz[k])):
                raise PathError(f"via_points.{n}", f"coordinates must be finite, got {xyz[k].tolist()}")
        if len(names) > 1:
            # k-d tree: the pairs closer than the tolerance in O(V log V), never a V x V array;
            # the closest pair (then the first in row-major order) is named
            from scipy.spatial import cKDTree
            close = cKDTree(xyz).query_pairs(COINCIDENT_TOL * (1 + 1e-9), output_type="ndarray")
            if len(close):
                dist = np.linalg.norm(xyz[close[:, 0]] - xyz[close[:, 1]], axis=1)
                k = np.lexsort((close[:, 1], close[:, 0], dist))[0]
                i, j = int(close[k, 0]), int(close[k, 1])
            if len(close) and np.linalg.norm(xyz[i] - xyz[j]) <= COINCIDENT_TOL:
                raise PathError(f"via_points.{names[j]}",
                                f"coincides with via point {names[i]!r}; a via point visited "
                                "several times is given once and reached by several segments")
        if not self.segments:
            raise PathError("segments", "at least one segment is needed")
        seen: dict[frozenset, int] = {}
        index = {n: k for k, n in enumerate(names)}
        for k, (a, b) in enumerate(self.segments):
            for end in (a, b):
                if end not in index:
                    raise PathError(f"segments[{k}]", f"unknown via point {end!r}; known: "
                                                      f"{_some(names)}")
        ends = np.array([(index[a], index[b]) for a, b in self.segments], dtype=np.int64)
        short = np.linalg.norm(xyz[ends[:, 0]] - xyz[ends[:, 1]], axis=1) <= COINCIDENT_TOL
        for k, (a, b) in enumerate(self.segments):
            if a == b or short[k]:
                raise PathError(f"segments[{k}]", f"zero-length segment [{a}, {b}]")
            key = frozenset((a, b))
            if key in seen:
                raise PathError(f"segments[{k}]",
                                f"duplicate of segments[{seen[key]}] [{a}, {b}] (segments are "
                                "undirected; repeats needed by the route are added automatically)")
            seen[key] = k
        used = {v for s in self.segments for v in s}
        for n in names:
            if n not in used:
                raise PathError(f"via_points.{n}", "is not an end of any segment")
        # connectivity (union-find over the segment graph)
        parent = {n: n for n in names}

        def find(x):
            while parent[x] != x:
                parent[x] = parent[parent[x]]
                x = parent[x]
            return x

        for a, b in self.segments:
            parent[find(a)] = find(b)
        roots = {find(n) for n in names}
        if len(roots) > 1:
            comps: dict[str, list[str]] = {}
            for n in names:
                comps.setdefault(find(n), []).append(n)
            parts = sorted(comps.values(), key=lambda c: index[c[0]])
            shown = _some([p if len(p) <= 8 else p[:8] + ["..."] for p in parts])
            raise PathError("segments", f"the segments are not connected: {len(parts)} separate "
                            f"groups of via points {shown}; add segments joining them")
        if self.start is not None and self.start not in self.via_points:
            raise PathError("start", f"{self.start!r} is not a via point; known: {_some(names)}")
        if (self.n_points is None) == (self.spacing is None):
            raise PathError("n_points", "give exactly one of n_points and spacing")
        if self.n_points is not None and self.n_points < 2:
            raise PathError("n_points", f"must be >= 2, got {self.n_points}")
        if self.n_points is not None and self.n_points > admission.MAX_PATH_POINTS:
            raise PathError("n_points", f"{self.n_points:,} path points is more than the limit "
                                        f"of {admission.MAX_PATH_POINTS:,}")
        if self.spacing is not None and not (math.isfinite(self.spacing) and self.spacing > 0):
            raise PathError("spacing", f"must be a finite length > 0 [m], got {self.spacing}")
        for k, o in enumerate(self.orientations or []):
            if frozenset(o.segment) not in seen:
                raise PathError(f"orientations[{k}].segment",
                                f"{list(o.segment)} is not one of the segments")

    # -- parsing ----------------------------------------------------------------------
    @classmethod
    def parse(cls, data: Any, field: str = "path") -> "PathSpec":
        """Validate a mapping; any failure becomes :class:`PathError` with a dotted field."""
        try:
            return cls.model_validate(data)
        except pydantic.ValidationError as exc:
            raise path_error_from_validation(exc, field) from None


def _some(items: list, limit: int = 8) -> str:
    """``items`` for a message: the first ``limit`` and how many more."""
    if len(items) <= limit:
        return str(items)
    return str(items[:limit])[:-1] + f", ... ({len(items) - limit:,} more)]"


def path_error_from_validation(exc: pydantic.ValidationError, field: str = "path") -> PathError:
    """Turn the first error of a pydantic ValidationError of a PathSpec into a PathError."""
    err = exc.errors()[0]
    inner = (err.get("ctx") or {}).get("error")
    loc = ".".join(f"[{p}]" if isinstance(p, int) else str(p) for p in err["loc"]).replace(".[", "[")
    base = f"{field}.{loc}" if loc else field
    if isinstance(inner, ProblemError):  # a PathError, or a ProblemError of rcdpr.parsing
        sub = inner.field
        return PathError(f"{base}.{sub}" if sub else base, inner.problem)
    return PathError(base, err["msg"])


def load_path_spec(source: Any, base_dir: str | os.PathLike | None = None,
                   field: str = "path") -> PathSpec:
    """Load a PathSpec from a mapping, a PathSpec, or the name of a YAML file.

    A relative file name is resolved against ``base_dir`` (the problem YAML's directory).
    """
    if isinstance(source, PathSpec):
        return source
    if isinstance(source, (str, os.PathLike)):
        p = pathlib.Path(source)
        if not p.is_absolute() and base_dir is not None:
            p = pathlib.Path(base_dir) / p
        if not p.is_file():
            raise PathError(field, f"path file {str(p)!r} does not exist")
        try:
            data = read_yaml_file(p, str(p))
        except ProblemError as exc:
            raise PathError(field, str(exc)) from None
        if isinstance(data, dict) and "path" in data and "via_points" not in data:
            data = data["path"]
        return PathSpec.parse(data, field)
    return PathSpec.parse(source, field)
