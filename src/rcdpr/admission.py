"""Admission control (issue 14, D1/D2/D7): refuse, before allocating, what the machine cannot do.

One mechanism for the CLI and the nodes (they validate problems with the same core): every
count of the problem format has a bound (:data:`LIMITS`), and every stage that allocates in
proportion to a product of counts estimates its memory first (``estimate_*``) and
:func:`check_memory` refuses it when the estimate exceeds :func:`memory_budget`. The error is a
:class:`AdmissionError` (a :class:`~rcdpr.errors.ProblemError`) naming the field to change and
the estimate, so the CLI prints one line and exits 2.

The memory budget is half the machine's physical memory (``psutil``), or the environment
variable ``RCDPR_MEMORY_BUDGET`` (bytes, with an optional ``K``/``M``/``G`` suffix, e.g. ``8G``),
or what the process set with :func:`set_memory_budget` (the nodes' ``memory_budget``
parameter).

How the count bounds were chosen (ASSUMPTION, not in the paper): each is 70x-2000x the largest
value of the case study (500 path points, 14,400 configurations, 12 values per parameter, 23
via points, a handful of objects) and small enough that validating a problem at the bound
stays within seconds and a few hundred MB (10^6 configurations x 8 cables x 3 x 8 B of exit
points = 192 MB); the memory estimates decide whether the later stages fit.
"""

from __future__ import annotations

import os
import re

from rcdpr.errors import ProblemError

#: Environment variable overriding :func:`memory_budget` (bytes, optional K/M/G suffix).
MEMORY_ENV = "RCDPR_MEMORY_BUDGET"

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

#: ``{name: bound}``, for the documentation and the nodes' parameter descriptions.
LIMITS = {
    "path_points": MAX_PATH_POINTS, "via_points": MAX_VIA_POINTS, "segments": MAX_SEGMENTS,
    "parameter_values": MAX_PARAMETER_VALUES, "configurations": MAX_CONFIGURATIONS,
    "objects": MAX_OBJECTS, "mesh_bytes": MAX_MESH_BYTES,
    "mesh_triangles": MAX_MESH_TRIANGLES,
}


class AdmissionError(ProblemError):
    """A request refused before it runs: a count above its bound or a memory estimate above
    the budget. ``field`` names what to change; the message gives the estimate.
    """


_BUDGET_OVERRIDE = None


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
    """Bytes one stage may allocate: :func:`set_memory_budget`'s value, else
    :func:`default_memory_budget`.
    """
    override = _BUDGET_OVERRIDE
    return default_memory_budget() if override is None else override


def default_memory_budget() -> int:
    """``$RCDPR_MEMORY_BUDGET`` or half the physical memory [bytes]."""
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
    budget = memory_budget()
    if n_bytes > budget:
        tail = f"; {hint}" if hint else ""
        how = "the memory_budget parameter" if _BUDGET_OVERRIDE is not None else MEMORY_ENV
        raise AdmissionError(field, f"{what} needs about {human_bytes(n_bytes)}, more than the "
                                    f"memory budget of {human_bytes(budget)} (set "
                                    f"{how} to change it){tail}")


def estimate_configuration_bytes(n_configs: int, n_cables: int) -> float:
    """Exit points of every configuration (n_C, m, 3) float64, with the ~4 temporaries of the
    problem's validation (finite and base-bound masks) [bytes].
    """
    return 4.0 * n_configs * n_cables * 3 * 8


def estimate_map_bytes(n_configs: int, n_points: int, bytes_per_cell: int, *,
                       out_of_core: bool = False, chunk_bytes: float = 0.0) -> float:
    """The arrays of a feasibility map: n_C x n_P cells of ``bytes_per_cell`` (the itemsizes of
    ``FeasibilityMap.FIELDS``), twice (the computed chunks and the assembled map) [bytes].

    Out of core (issue 16: the map is assembled in the store's files, chunk by chunk) only the
    chunks in flight are in memory: ``chunk_bytes`` (the engine's cap of their working memory).
    """
    if out_of_core:
        return float(chunk_bytes)
    return 2.0 * n_configs * n_points * bytes_per_cell


#: A map is assembled on disk (out of core) when its in-memory estimate
#: (:func:`estimate_map_bytes`) exceeds this fraction of :func:`memory_budget` (ASSUMPTION,
#: issue 16: half, so that Step VII and the planners still have the other half; the 25 cm
#: outer map, 0.34 GB, stays in memory, the 10 cm one, 8.3 GB, goes to disk on a 24 GB
#: machine).
IN_MEMORY_FRACTION = 0.5


def map_fits_in_memory(n_configs: int, n_points: int, bytes_per_cell: int) -> bool:
    """True when a map of this size is assembled in memory (see :data:`IN_MEMORY_FRACTION`)."""
    return estimate_map_bytes(n_configs, n_points, bytes_per_cell) <= \
        IN_MEMORY_FRACTION * memory_budget()

