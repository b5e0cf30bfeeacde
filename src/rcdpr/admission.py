"""Admission control: refuse, before allocating or computing, what the machine cannot do.

One mechanism for the CLI and the nodes (they validate problems with the same core): every
count of the problem format has a bound (:data:`LIMITS`), every stage that allocates in
proportion to a product of counts estimates its memory first (``estimate_*``) and
:func:`check_memory` refuses it when the estimate exceeds :func:`memory_budget`, and the map
estimates its time (measured right before it starts) and :func:`check_time` refuses it above
:func:`time_limit`. One :class:`RequestEstimate` per request
(:func:`rcdpr.mapping.engine.estimate_request`) gathers its counts (cables and facets,
triangles, via points, segments, path points, configurations), the memory of its stages (map,
Step VII) and the time of its map; :meth:`~RequestEstimate.check` refuses it before the stage
that would exceed a limit starts. The error is an
:class:`AdmissionError` (a :class:`~rcdpr.errors.ProblemError`) naming the field to change, the
limit and the estimate, so the CLI prints one line and exits 2.

The memory budget (:func:`memory_budget`) is the tightest of

* half the machine's physical memory (``psutil``) -- or, instead, the environment variable
  ``RCDPR_MEMORY_BUDGET`` (bytes, with an optional ``K``/``M``/``G`` suffix, e.g. ``8G``; the
  CLI's ``--memory-budget``) or what the process set with :func:`set_memory_budget` (the
  nodes' ``memory_budget`` parameter);
* :data:`HARD_LIMIT_FRACTION` of the address space left under ``RLIMIT_AS`` (``ulimit -v``):
  the soft limit minus the process's current virtual size;
* :data:`HARD_LIMIT_FRACTION` of the memory left under the process's cgroup limit (v2
  ``memory.max`` minus ``memory.current``, v1 ``memory.limit_in_bytes`` minus
  ``memory.usage_in_bytes``, both less the reclaimable ``inactive_file`` of ``memory.stat``;
  the tightest over the cgroup and its ancestors).

The time limit (:func:`time_limit`) is :data:`DEFAULT_TIME_LIMIT`, or ``RCDPR_TIME_LIMIT``
(seconds; the CLI's ``--time-limit``), or :func:`set_time_limit` (the feasibility node's
``time_limit`` parameter).

How the count bounds were chosen (ASSUMPTION, not in the paper): each is 70x-2000x the largest
value of the case study (500 path points, 14,400 configurations, 12 values per parameter, 23
via points, a handful of objects) and small enough that validating a problem at the bound
stays within seconds and a few hundred MB (10^6 configurations x 8 cables x 3 x 8 B of exit
points = 192 MB); the memory estimates decide whether the later stages fit.
"""

from __future__ import annotations

import math
import os
import re
import resource
from dataclasses import dataclass
from typing import Optional

from rcdpr.errors import ProblemError, setting

#: Environment variable overriding :func:`memory_budget` (bytes, optional K/M/G suffix).
MEMORY_ENV = "RCDPR_MEMORY_BUDGET"
#: Environment variable overriding :func:`time_limit` (seconds; 0: no limit).
TIME_ENV = "RCDPR_TIME_LIMIT"
#: Estimated map time above which a map is refused unless the limit is raised [s]
#: (ASSUMPTION: one hour -- 7x the bundled 10 cm outer map on this 2-core machine, so every
#: bundled case and bench passes, while the hours of an unsupported cable count or a
#: mistyped grid are refused before they start).
DEFAULT_TIME_LIMIT = 3600.0
#: Fraction of what is left under a hard limit (RLIMIT_AS, cgroup) that one stage may take
#: (ASSUMPTION: the estimates count the large arrays only; the rest -- temporaries, thread
#: stacks, malloc arenas reserving address space -- must fit in the other quarter, which the
#: 10^6-configuration x 200-point probe under ``ulimit -v 6000000`` needs).
HARD_LIMIT_FRACTION = 0.75
#: Where the cgroup hierarchies are mounted and where the process's cgroup is named.
CGROUP_ROOT = "/sys/fs/cgroup"
PROC_CGROUP = "/proc/self/cgroup"

#: Discretized path points n_P (``path.n_points``, or what ``path.spacing`` gives).
MAX_PATH_POINTS = 1_000_000
#: Via points of a path (``path.via_points``) and segments (``path.segments``).
MAX_VIA_POINTS = 10_000
MAX_SEGMENTS = 100_000
#: Values of one design parameter (``layout.parameters.<name>.values``).
MAX_PARAMETER_VALUES = 10_000
#: Configurations n_C = product of the value counts (Step III).
MAX_CONFIGURATIONS = 1_000_000
#: Environment objects (``environment.objects``).
MAX_OBJECTS = 10_000
#: Bytes of one mesh file (``environment.objects[k].file``), checked before reading it.
MAX_MESH_BYTES = 256 * 2 ** 20
#: Triangles of one mesh (``environment.objects[k]``, a file or a ROS ``shape_msgs/Mesh``),
#: counted before the mesh is parsed (:mod:`rcdpr.model.mesh_file`): 5,000,000 maps within
#: ~3 GB peak (docs/collision.md); a binary STL of this many is 250 MB, under MAX_MESH_BYTES.
MAX_MESH_TRIANGLES = 5_000_000

#: Cables m (``robot.anchors``). Below 6 a 6-DoF platform cannot be fully constrained (rank
#: W < 6: never wrench feasible). Above 24 the capacity margin's C(m, 5) facets per pose
#: (42,504 at m = 24, 9.7x m = 16, a few ms per pose and core, BENCHMARKS.md) make even a
#: 10^5-pose map take many core-minutes, growing like C(m, 5): the bound keeps the work per
#: pose bounded (rcdpr.constraints.wrench).
MIN_CABLES = 6
MAX_CABLES = 24

#: ``{name: bound}``, for the documentation and the nodes' parameter descriptions.
LIMITS = {
    "path_points": MAX_PATH_POINTS, "via_points": MAX_VIA_POINTS, "segments": MAX_SEGMENTS,
    "parameter_values": MAX_PARAMETER_VALUES, "configurations": MAX_CONFIGURATIONS,
    "objects": MAX_OBJECTS, "mesh_bytes": MAX_MESH_BYTES,
    "mesh_triangles": MAX_MESH_TRIANGLES, "cables": MAX_CABLES,
}


def cable_count_error(m: int) -> Optional[str]:
    """The one-line refusal of an unsupported cable count m, or None when m is supported."""
    if MIN_CABLES <= m <= MAX_CABLES:
        return None
    why = ("a 6-DoF platform needs at least 6" if m < MIN_CABLES else
           f"C({m}, 5) = {math.comb(m, 5):,} capacity-margin facets per pose is unbounded work")
    return f"{m} cables: rcdpr supports {MIN_CABLES} to {MAX_CABLES} cables ({why})"


class AdmissionError(ProblemError):
    """A request refused before it runs: a count above its bound or a memory estimate above
    the budget. ``field`` names what to change; the message gives the estimate.
    """


_BUDGET_OVERRIDE = None
_TIME_OVERRIDE = None


def set_memory_budget(n_bytes) -> None:
    """Set the process's memory budget [bytes] (``None``: back to :func:`default_memory_budget`).

    A node calls it once with its ``memory_budget`` parameter; every later
    :func:`check_memory` of the process compares with it.
    """
    global _BUDGET_OVERRIDE
    if n_bytes is not None and (isinstance(n_bytes, bool) or int(n_bytes) != n_bytes
                                or n_bytes <= 0):
        raise AdmissionError("memory_budget", f"must be a number of bytes > 0, got {n_bytes!r}")
    _BUDGET_OVERRIDE = None if n_bytes is None else int(n_bytes)


def memory_budget() -> int:
    """Bytes one stage may allocate: the tightest of :func:`memory_budget_terms`."""
    return int(min(memory_budget_terms().values()))


def memory_budget_terms() -> dict:
    """``{description: bytes}`` of every limit in force (module docstring); the budget is the
    smallest. The first term is the chosen budget (:func:`set_memory_budget`, ``$RCDPR_MEMORY_BUDGET``)
    or half the physical memory; the others appear when a hard limit is set.
    """
    override = _BUDGET_OVERRIDE
    if override is not None:
        terms = {"the memory_budget parameter": override}
    elif os.environ.get(MEMORY_ENV, "").strip():
        terms = {MEMORY_ENV: default_memory_budget()}
    else:
        terms = {"half the physical memory": default_memory_budget()}
    rl = rlimit_as_headroom()
    if rl is not None:
        limit, left = rl
        terms[f"{HARD_LIMIT_FRACTION:g} of the {human_bytes(left)} left under RLIMIT_AS "
              f"(ulimit -v) = {human_bytes(limit)}"] = int(HARD_LIMIT_FRACTION * left)
    cg = cgroup_memory()
    if cg is not None:
        limit, used, where = cg
        left = max(limit - used, 0)
        terms[f"{HARD_LIMIT_FRACTION:g} of the {human_bytes(left)} left under the cgroup "
              f"limit {human_bytes(limit)} ({where})"] = int(HARD_LIMIT_FRACTION * left)
    return terms


def memory_budget_source() -> str:
    """Which term of :func:`memory_budget_terms` sets the budget (for messages and logs)."""
    terms = memory_budget_terms()
    return min(terms, key=terms.get)


def rlimit_as_headroom():
    """``(soft RLIMIT_AS, bytes left under it)`` [bytes], or None when unlimited."""
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft == resource.RLIM_INFINITY or soft <= 0:
        return None
    return int(soft), max(int(soft) - _virtual_size(), 0)


def _virtual_size() -> int:
    """The process's current virtual memory size [bytes] (``VmSize`` of /proc/self/status)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("VmSize:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    import psutil

    return int(psutil.Process().memory_info().vms)


def _read_int(path) -> Optional[int]:
    try:
        with open(path, encoding="ascii") as fh:
            text = fh.read().strip()
    except (OSError, UnicodeDecodeError):
        return None
    if text == "max":
        return None
    try:
        return int(text)
    except ValueError:
        return None


def _inactive_file(directory) -> int:
    """Reclaimable page cache of a cgroup (``inactive_file`` of its ``memory.stat``) [bytes]."""
    try:
        with open(os.path.join(directory, "memory.stat"), encoding="ascii") as fh:
            for line in fh:
                name, _, value = line.partition(" ")
                if name in ("inactive_file", "total_inactive_file"):
                    return int(value)
    except (OSError, ValueError):
        pass
    return 0


#: cgroup v1 reports "no limit" as a huge number (PAGE_COUNTER_MAX pages); anything above this
#: is treated as unlimited [bytes].
_CGROUP_UNLIMITED = 1 << 60


def cgroup_memory(root: Optional[str] = None, proc_cgroup: Optional[str] = None):
    """``(limit, usage, file)`` of the tightest memory limit of the process's cgroup and its
    ancestors [bytes], or None when there is none.

    cgroup v2: ``<root>/<path>/memory.max`` and ``memory.current``; v1:
    ``<root>/memory/<path>/memory.limit_in_bytes`` and ``memory.usage_in_bytes``; usage less
    the ``inactive_file`` of ``memory.stat`` (page cache the kernel reclaims first). ``<path>``
    is the process's entry in ``/proc/self/cgroup``; inside a container, whose cgroup is
    mounted as the root, the directories along that path may not exist and the mount root's
    own files count.
    """
    root = CGROUP_ROOT if root is None else root
    proc_cgroup = PROC_CGROUP if proc_cgroup is None else proc_cgroup
    try:
        with open(proc_cgroup, encoding="utf-8") as fh:
            entries = [line.rstrip("\n").split(":", 2) for line in fh if line.count(":") >= 2]
    except OSError:
        return None
    candidates = []                                  # (directory, limit file, usage file)
    for _, controllers, path in entries:
        rel = path.strip("/")
        if controllers == "":                        # v2 unified hierarchy
            base, files = root, ("memory.max", "memory.current")
        elif "memory" in controllers.split(","):
            base, files = os.path.join(root, "memory"), ("memory.limit_in_bytes",
                                                         "memory.usage_in_bytes")
        else:
            continue
        parts = rel.split("/") if rel else []
        for k in range(len(parts), -1, -1):          # the cgroup, then its ancestors
            candidates.append((os.path.join(base, *parts[:k]), *files))
    best = None
    for directory, limit_file, usage_file in candidates:
        limit = _read_int(os.path.join(directory, limit_file))
        if limit is None or limit >= _CGROUP_UNLIMITED:
            continue
        usage = _read_int(os.path.join(directory, usage_file)) or 0
        usage = max(usage - _inactive_file(directory), 0)
        if best is None or limit - usage < best[0] - best[1]:
            best = (int(limit), int(usage), os.path.join(directory, limit_file))
    return best


def default_memory_budget() -> int:
    """``$RCDPR_MEMORY_BUDGET`` or half the physical memory [bytes] (before the hard limits
    of :func:`memory_budget_terms`).
    """
    text = os.environ.get(MEMORY_ENV, "").strip()
    if text:
        m = re.fullmatch(r"(\d+(?:\.\d*)?)\s*([kKmMgGtT]?)[bB]?", text)
        if m is None:
            raise AdmissionError(MEMORY_ENV, f"must be a size in bytes like 8G or 500M, got "
                                             f"{text!r}")
        scale = {"": 1, "k": 2 ** 10, "m": 2 ** 20, "g": 2 ** 30, "t": 2 ** 40}
        return int(float(m.group(1)) * scale[m.group(2).lower()])
    import psutil

    return int(psutil.virtual_memory().total // 2)


def human_bytes(n: float) -> str:
    """``1.6e11`` -> ``"149.0 GiB"``."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} PiB"  # pragma: no cover


def check_count(field: str, n: int, limit: int, what: str) -> None:
    """Refuse ``n`` ``what`` (e.g. "path points") above ``limit`` (:class:`AdmissionError`)."""
    if n > limit:
        raise AdmissionError(field, f"{int(n):,} {what} is more than the limit of {limit:,}")


def set_time_limit(seconds) -> None:
    """Set the process's time limit of a map [s] (0: none; ``None``: back to the default).

    A node calls it once with its ``time_limit`` parameter.
    """
    global _TIME_OVERRIDE
    if seconds is not None and (isinstance(seconds, bool) or not isinstance(seconds, (int, float))
                                or not math.isfinite(seconds) or seconds < 0):
        raise AdmissionError("time_limit", f"must be a time >= 0 [s] (0: none), got {seconds!r}")
    _TIME_OVERRIDE = None if seconds is None else float(seconds)


def time_limit() -> float:
    """Largest estimated map time admitted [s] (``inf``: none): :func:`set_time_limit`'s
    value, else ``$RCDPR_TIME_LIMIT``, else :data:`DEFAULT_TIME_LIMIT`.
    """
    if _TIME_OVERRIDE is not None:
        value = _TIME_OVERRIDE
    else:
        text = os.environ.get(TIME_ENV, "").strip()
        if not text:
            return DEFAULT_TIME_LIMIT
        try:
            value = float(text)
        except ValueError:
            value = float("nan")
        if not math.isfinite(value) or value < 0:
            raise AdmissionError(TIME_ENV, f"must be a time >= 0 [s] (0: none), got {text!r}")
    return math.inf if value == 0 else value


def human_seconds(s: float) -> str:
    """``5400`` -> ``"1.5 h"``, ``42`` -> ``"42 s"``."""
    if not math.isfinite(s):
        return "unbounded"
    if s < 1:
        return f"{s:.2f} s"
    if s < 120:
        return f"{s:.0f} s"
    if s < 7200:
        return f"{s / 60:.0f} min"
    if s < 172800:
        return f"{s / 3600:.1f} h"
    return f"{s / 86400:.1f} days"


#: What :class:`RequestEstimate` counts, with the limit of :data:`LIMITS` it is checked
#: against (None, or a name not in LIMITS: reported only): ``{count: (limit name, what)}``.
COUNTED = {
    "cables": ("cables", "cables"),
    "facets": (None, "capacity-margin facets C(m, 5) per pose"),
    "triangles": ("mesh_triangles", "triangles in the largest mesh"),
    "via_points": ("via_points", "via points"),
    "segments": ("segments", "segments"),
    "path_points": ("path_points", "path points"),
    "configurations": ("configurations", "configurations"),
}


@dataclass(frozen=True)
class RequestEstimate:
    """One request's admission estimate: what it counts, the memory of its stages and, once
    measured, the time of its map; :meth:`check` refuses it naming the limit and the estimate.

    Built by :func:`rcdpr.mapping.engine.estimate_request` before anything large is allocated;
    the time (:meth:`with_time`) comes from
    :func:`rcdpr.mapping.engine.measure_pose_cost` right before the map starts: its poses x
    the wall time per pose measured on a sample of them with the map's own kernels.

    Attributes
    ----------
    counts : dict
        ``{name: n}`` for the names of :data:`COUNTED` (``triangles``: of the largest mesh).
    memory : dict
        ``{stage: bytes}``: the largest arrays each stage holds at once (the stages run one
        after the other; the map's arrays stay for Step VII).
    n_configs, n_points : int
        Size of the map still to compute (a resumed map: the remaining configurations).
    out_of_core : bool
        The map is assembled on disk (its memory: the chunks in flight).
    seconds_per_pose : float or None
        Wall time per pose [s] with ``workers`` threads, JIT compilation excluded; None until
        measured.
    sample_poses, workers : int
    """

    counts: dict
    memory: dict
    n_configs: int
    n_points: int
    out_of_core: bool = False
    seconds_per_pose: Optional[float] = None
    sample_poses: int = 0
    workers: int = 1

    @property
    def poses(self) -> int:
        return int(self.n_configs) * int(self.n_points)

    @property
    def seconds(self) -> float:
        """Estimated map time [s] (``nan`` until measured)."""
        return math.nan if self.seconds_per_pose is None else self.poses * self.seconds_per_pose

    @property
    def peak_bytes(self) -> float:
        return max(self.memory.values(), default=0.0)

    @property
    def peak_stage(self) -> str:
        return max(self.memory, key=self.memory.get) if self.memory else ""

    def with_time(self, seconds_per_pose: float, sample_poses: int, workers: int,
                  n_configs: Optional[int] = None) -> "RequestEstimate":
        """A copy with the measured map time (and the configurations left to do)."""
        import dataclasses

        return dataclasses.replace(self, seconds_per_pose=float(seconds_per_pose),
                                   sample_poses=int(sample_poses), workers=int(workers),
                                   n_configs=self.n_configs if n_configs is None else n_configs)

    def _what(self) -> str:
        c = self.counts
        return (f"the feasibility map ({self.n_configs:,} configurations x {self.n_points:,} "
                f"path points, m = {c.get('cables', '?')})")

    def __str__(self) -> str:
        c = self.counts
        parts = [f"estimate: {self.n_configs:,} configurations x {self.n_points:,} path points "
                 f"= {self.poses:,} poses"]
        if self.seconds_per_pose is not None:
            parts[0] += (f" x {1e6 * self.seconds_per_pose:.3g} us/pose = about "
                         f"{human_seconds(self.seconds)} (m = {c.get('cables')}, "
                         f"{c.get('facets', 0):,} facets; per-pose wall time measured on "
                         f"{self.sample_poses:,} sample poses with the map's kernels, "
                         f"{self.workers} thread{'s' if self.workers != 1 else ''}, JIT "
                         "compilation excluded)")
        parts.append(f"memory about {human_bytes(self.peak_bytes)} ({self.peak_stage})")
        return "; ".join(parts)

    def check_counts(self) -> None:
        """Refuse a count above its limit in :data:`LIMITS`."""
        for name, (limit_name, what) in COUNTED.items():
            limit = LIMITS.get(limit_name) if limit_name else None
            if limit is not None and name in self.counts:
                check_count(name, self.counts[name], limit, what)

    def check_memory(self) -> None:
        """Refuse the stage with the largest memory estimate above :func:`memory_budget`."""
        stage = self.peak_stage
        if stage:
            disk = ", assembled on disk" if self.out_of_core else ""
            check_memory("layout.parameters", self.memory[stage],
                         f"{stage} ({self.n_configs:,} configurations x {self.n_points:,} "
                         f"path points{disk})",
                         "use fewer parameter values or fewer path points (path.n_points / "
                         "path.spacing)" + ("" if self.out_of_core else ", or give a map "
                                            "store (the map is then assembled on disk)"))

    def check_time(self) -> None:
        """Refuse a measured map time above :func:`time_limit`."""
        if self.seconds_per_pose is not None:
            check_time("layout.parameters", self.seconds,
                       f"{self._what()[:-1]}; {self.poses:,} poses x "
                       f"{1e6 * self.seconds_per_pose:.3g} us/pose measured)",
                       "or use fewer parameter values or fewer path points")

    def check(self) -> None:
        """Check counts, then memory, then (when measured) time.

        The first limit exceeded raises :class:`AdmissionError` with the limit and the estimate.
        """
        self.check_counts()
        self.check_memory()
        self.check_time()


def check_time(field: str, seconds: float, what: str, hint: str = "") -> None:
    """Refuse a computation whose estimated time exceeds :func:`time_limit` [s]."""
    limit = time_limit()
    if seconds > limit:
        tail = f" {hint}" if hint else ""
        raise AdmissionError(field, f"{what} is estimated at about {human_seconds(seconds)}, "
                                    f"more than the time limit of {human_seconds(limit)}; raise "
                                    f"{setting('time_limit')} (seconds, 0 = none) to run it"
                                    f"{tail}")


def check_memory(field: str, n_bytes: float, what: str, hint: str = "") -> None:
    """Refuse a stage whose estimated memory ``n_bytes`` exceeds :func:`memory_budget`.

    Parameters
    ----------
    field : str
        What to change (``layout.parameters``, ``path.n_points``, ``budget``).
    n_bytes : float
        The estimate (``estimate_*``) [bytes].
    what : str
        The stage and its size, e.g. ``"the feasibility map (13,000,000 configurations x 500
        points)"``.
    hint : str
        How to get under the budget (appended).
    """
    terms = memory_budget_terms()
    source = min(terms, key=terms.get)
    budget = terms[source]
    if n_bytes > budget:
        tail = f"; {hint}" if hint else ""
        knob = f"{MEMORY_ENV} or {setting('memory_budget')}"
        change = {"the memory_budget parameter": "the memory_budget parameter",
                  MEMORY_ENV: f"{MEMORY_ENV}; set it or {setting('memory_budget')} to change it",
                  "half the physical memory": f"half the physical memory; set {knob} to change "
                                              "it"}.get(source, f"{source}; raise that limit")
        raise AdmissionError(field, f"{what} needs about {human_bytes(n_bytes)}, more than the "
                                    f"memory budget of {human_bytes(budget)} ({change}){tail}")


def estimate_configuration_bytes(n_configs: int, n_cables: int) -> float:
    """Exit points of every configuration (n_C, m, 3) float64, with the ~4 temporaries of the
    problem's validation (finite and base-bound masks) [bytes].
    """
    return 4.0 * n_configs * n_cables * 3 * 8


def estimate_map_bytes(n_configs: int, n_points: int, bytes_per_cell: int, *,
                       out_of_core: bool = False, chunk_bytes: float = 0.0) -> float:
    """The arrays of a feasibility map: n_C x n_P cells of ``bytes_per_cell`` (the itemsizes of
    ``FeasibilityMap.FIELDS``), twice (the computed chunks and the assembled map) [bytes].

    Out of core (the map is assembled in the store's files, chunk by chunk) only the
    chunks in flight are in memory: ``chunk_bytes`` (the engine's cap of their working memory).
    """
    if out_of_core:
        return float(chunk_bytes)
    return 2.0 * n_configs * n_points * bytes_per_cell


#: Cells (configurations x points) Step VII cleans at once
#: (:func:`rcdpr.planning.selection.clean_rows`): its temporaries are
#: :data:`SELECTION_BYTES_PER_CELL` a cell, so a block costs ~100 MB whatever the map's size.
SELECTION_BLOCK_CELLS = 1 << 22
#: Bytes per cell of Step VII's cleaning temporaries (int8 padding and difference, int32
#: deltas, int64 cumulative sum, run indices; :func:`rcdpr.planning.selection.clean_map`).
SELECTION_BYTES_PER_CELL = 24


def estimate_selection_bytes(n_configs: int, n_points: int, block_rows: int) -> float:
    """Step VII on a map: the cleaned map (one byte a cell) plus the temporaries of one block
    of ``block_rows`` configurations [bytes].
    """
    return float(n_configs) * n_points + SELECTION_BYTES_PER_CELL * block_rows * n_points


#: A map is assembled on disk (out of core) when its in-memory estimate
#: (:func:`estimate_map_bytes`) exceeds this fraction of :func:`memory_budget` (ASSUMPTION,
#: half, so that Step VII and the planners still have the other half; the 25 cm
#: outer map, 0.34 GB, stays in memory, the 10 cm one, 8.3 GB, goes to disk on a 24 GB
#: machine).
IN_MEMORY_FRACTION = 0.5


def map_fits_in_memory(n_configs: int, n_points: int, bytes_per_cell: int) -> bool:
    """True when a map of this size is assembled in memory (see :data:`IN_MEMORY_FRACTION`)."""
    return estimate_map_bytes(n_configs, n_points, bytes_per_cell) <= \
        IN_MEMORY_FRACTION * memory_budget()

