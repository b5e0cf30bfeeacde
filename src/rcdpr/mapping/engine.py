"""The feasibility-map engine (paper §3.6, Definition 1, eq. 10).

:func:`compute_map` evaluates ``F[j, i]`` for every configuration ``j`` and path point ``i``
together with the metrics the cost functions need (capacity margin, tension norm, position
error) and the bitmask of violated constraints. It calls exactly the kernels of
:func:`rcdpr.constraints.evaluate.evaluate_poses` (``statics.cable_geometry`` / ``wrench_matrix``,
``wrench.capacity_margin``, the segment-distance routine behind
``collision.cable_cable_min_distance``, ``collision.environment_min_distance``,
``evaluate.tension_stage`` = ``wrench.min_norm_tensions`` + ``stiffness.stiffness_pose_errors``)
but exploits the structure of a layout parametrization:

1. **Per distinct exit point** (prepared once, :func:`prepare`): each cable's exit point takes
   only ``u_c`` distinct values over the configuration set (outer case: 120 per cable against
   14,400 configurations). Cable vectors, lengths, unit vectors, the wrench-matrix column
   ``[u; r x u]`` and the cable-environment distance (§3.5.3) are computed once per (cable,
   distinct exit point, path point) and gathered per configuration (for meshes only its side
   of the collision threshold is exact: :mod:`rcdpr.constraints.mesh`).
2. **Per distinct pair of exit points** (per chunk): the distance between cables ``c1`` and
   ``c2`` (eq. 7) depends only on the pair ``(a_c1, a_c2)``; it is computed once per distinct
   pair in the chunk (configuration order makes chunks share most pairs).
3. **Capacity margin, tensions, pose errors** (eqs. 19, 3, 4, 8, 9; compiled kernels of
   :mod:`rcdpr.constraints.wrench` and :mod:`rcdpr.constraints.stiffness`). Where they are computed is a setting
   (:class:`MapSettings`, ``metrics``), ``F`` is the same in both modes:

   ``metrics="all"``
       at every pose: every ``failed`` bit and every metric equals
       :func:`rcdpr.constraints.evaluate.evaluate_poses` (tested), so the per-constraint failure counts
       are exact.
   ``metrics="culled"`` (default)
       the cheap constraints (interference, environment; computed everywhere, their bits are
       exact) are applied first; the capacity margin is computed only where both pass (NaN
       elsewhere), tensions and pose errors only where moreover the margin is > 0 (NaN
       elsewhere). For m > 8 the margin kernel stops at the first violated facet
       (``sign_only``): a margin <= 0 is then an upper bound (still <= 0), a positive one is
       exact. The wrench bit is then exact on the poses with a margin, the pose-error bit
       on the poses with a positive margin, and unset elsewhere ("not evaluated"). The cost
       functions only need the metrics where ``F = 1``, which both modes give identically.
       About 4-6x faster on the outer case (most poses fail a cheap constraint), hence the
       default; use ``"all"`` for exact per-constraint failure counts everywhere.

Memory is bounded by processing the configurations in chunks (size from the available memory,
:func:`auto_chunk_size`). Chunks run on a thread pool of ``workers`` threads (numpy and the
numba kernels release the GIL), or on a ``dask.distributed`` cluster (``scheduler=``). With a
:class:`rcdpr.mapping.store.MapStore`, finished chunks are persisted as they complete, so a cancelled or
killed computation resumes, and the assembled map is cached under its content key. The time
estimate before the map (:func:`measure_pose_cost`) is measured on blocks of the map's own
rows, which then are chunks of the map.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import itertools
import logging
import math
import os
import threading
import time
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from rcdpr import admission
from rcdpr.constraints import collision, statics, wrench
from rcdpr.constraints.evaluate import _constraint_inputs, combine, tension_stage
from rcdpr.errors import Cancelled, ProblemError
from rcdpr.mapping import _kernels as K
from rcdpr.mapping.fmap import FeasibilityMap
from rcdpr.mapping.key import MapSettings, kernel_version, resolve_path
from rcdpr.mapping.lookup import cached_map
from rcdpr.progress import ProgressCallback, Tracker

__all__ = ["compute_map", "prepare", "compute_chunk", "plan_chunks", "auto_chunk_size",
           "MapContext", "measure_pose_cost", "TimeSample", "estimate_request", "map_memory",
           "STAGE"]

#: Stage name of the map computation in progress reports and messages.
STAGE = "feasibility map"

log = logging.getLogger(__name__)

@dataclass
class MapContext:
    """Everything a chunk needs; built once by :func:`prepare` (picklable, ~50 MB outer case).

    Attributes
    ----------
    problem : rcdpr.model.Problem
    settings : MapSettings
    positions : (n_P, 3); rotations : (n_P, 3, 3)
    inverse : int (n_configs, m)
        Index of each configuration's exit point among its cable's distinct exit points.
    exits : (m, U, 3)
        Distinct exit points per cable, padded to ``U = max_c u_c`` [m].
    n_exits : int (m,)
        ``u_c``.
    r, platform : (n_P, m, 3)
        ``R b_i`` and ``B_i = t + R b_i`` per path point [m].
    wtab : (m, U, n_P, 6)
        Wrench-matrix column ``[u; r x u]`` per (cable, distinct exit point, path point).
    utab : (m, U, n_P, 3); ltab : (m, U, n_P)
        Unit vectors and lengths [m].
    dtab : (m, U, n_P)
        Cable-environment distance [m] (padding: inf); exact for primitives, for meshes a
        value on the same side of the collision threshold as the exact distance
        (``decide_below`` of :func:`rcdpr.constraints.collision.environment_min_distance`).
    estimate : rcdpr.admission.RequestEstimate
        The request's admission estimate (:func:`estimate_request`), checked before the
        tables were allocated.
    """

    problem: object
    settings: MapSettings
    positions: np.ndarray
    rotations: np.ndarray
    inverse: np.ndarray
    exits: np.ndarray
    n_exits: np.ndarray
    r: np.ndarray
    platform: np.ndarray
    wtab: np.ndarray
    utab: np.ndarray
    ltab: np.ndarray
    dtab: np.ndarray
    consts: dict = field(default_factory=dict)
    estimate: Optional[admission.RequestEstimate] = None

    @property
    def n_configs(self) -> int:
        return int(self.inverse.shape[0])

    @property
    def n_points(self) -> int:
        return int(self.positions.shape[0])

    @property
    def n_cables(self) -> int:
        return int(self.inverse.shape[1])


#: Cap of the memory of the chunks in flight [bytes] (:func:`auto_chunk_size`); what an
#: out-of-core map holds in memory besides the tables of :func:`prepare`.
CHUNK_MEMORY_CAP = 3 << 29

#: Longest a chunk should take [s] (one thread): with an automatic chunk size, the measured
#: per-pose cost (:func:`measure_pose_cost`) caps the chunk so that progress is reported and
#: cancellation polled every few seconds (ASSUMPTION: 2 s; a chunk's fixed costs are ~10 ms).
CHUNK_SECONDS = 2.0

#: Bytes of one (configuration, point) cell of the map: the itemsizes of FeasibilityMap.FIELDS.
CELL_BYTES = sum(dt.itemsize for dt in FeasibilityMap.FIELDS.values())


def map_memory(n_c: int, n_p: int, m: int, u: int, out_of_core: bool = False) -> dict:
    """``{stage: bytes}`` of a map and of Step VII on it (:class:`rcdpr.admission.RequestEstimate`).

    * the map: its arrays (:func:`rcdpr.admission.estimate_map_bytes`; out of core, only the
      chunks in flight, :data:`CHUNK_MEMORY_CAP`) plus the tables of :func:`prepare` (wtab,
      utab, ltab, dtab: 11 float64 per cable, exit point and path point);
    * Step VII: the map's arrays (none in memory out of core) and the cleaned map with one
      block of temporaries (:func:`rcdpr.admission.estimate_selection_bytes`).
    """
    rows = max(1, min(n_c, admission.SELECTION_BLOCK_CELLS // max(n_p, 1)))
    held = 0.0 if out_of_core else float(n_c) * n_p * CELL_BYTES
    return {"the feasibility map":
            admission.estimate_map_bytes(n_c, n_p, CELL_BYTES, out_of_core=out_of_core,
                                         chunk_bytes=CHUNK_MEMORY_CAP) + 11.0 * 8 * m * u * n_p,
            "Step VII on the map": held + admission.estimate_selection_bytes(n_c, n_p, rows)}


def estimate_request(problem, path=None, *, out_of_core: bool = False,
                     n_exits=None) -> admission.RequestEstimate:
    """The admission estimate of a map request (:class:`rcdpr.admission.RequestEstimate`):
    its counts -- cables and capacity-margin facets C(m, 5), triangles of the largest mesh,
    via points and segments of the path, path points, configurations -- and the memory of
    :func:`map_memory`; the time is added by :func:`compute_map` once measured.

    ``n_exits``: distinct exit points per cable when already known (else computed).
    """
    path = resolve_path(problem, path)
    cs = problem.configurations()
    m = int(np.asarray(problem.robot.anchors).reshape(-1, 3).shape[0])
    if n_exits is None:
        exits, _ = cs.distinct_exit_points()
        n_exits = [np.asarray(e).reshape(-1, 3).shape[0] for e in exits]
    n_p = int(len(path.positions))
    spec = getattr(problem, "path", None)
    counts = {"cables": m, "facets": math.comb(m, 5), "path_points": n_p,
              "configurations": int(cs.n_configs),
              "triangles": max((len(mesh.faces) for mesh in problem.environment.meshes()),
                               default=0)}
    for name in ("via_points", "segments"):
        if hasattr(spec, name):
            counts[name] = len(getattr(spec, name))
    memory = map_memory(int(cs.n_configs), n_p, m, int(max(n_exits, default=0)), out_of_core)
    return admission.RequestEstimate(counts=counts, memory=memory, n_configs=int(cs.n_configs),
                                     n_points=n_p, out_of_core=out_of_core)


def prepare(problem, path=None, settings: Optional[MapSettings] = None, *,
            out_of_core: bool = False, progress: Optional[ProgressCallback] = None) -> MapContext:
    """Per-(cable, distinct exit point, path point) quantities of step 1 (module docstring).

    ``out_of_core``: the map will be assembled on disk (admission counts only its chunks).
    ``progress``: reported per cable (stage ``"feasibility map: exit-point tables"``; the
    cable-environment distances of a large mesh make it long).

    Cost: ``sum_c u_c * n_P`` cable evaluations (outer case 8 x 120 x 450 = 432,000), instead
    of ``n_configs * n_P * m`` (51.8 M).
    """
    settings = MapSettings() if settings is None else settings
    path = resolve_path(problem, path)
    pos = np.ascontiguousarray(path.positions, float)
    rot = np.ascontiguousarray(path.rotations, float)
    cs = problem.configurations()
    exits, inverse = cs.distinct_exit_points()
    inverse = np.ascontiguousarray(inverse, dtype=np.int64)
    consts = _constraint_inputs(problem)
    anchors = consts["anchors"]
    m, n_p = anchors.shape[0], pos.shape[0]
    if inverse.shape != (cs.n_configs, m):
        raise ProblemError("layout", f"distinct_exit_points gave inverse of shape {inverse.shape}, "
                                     f"expected ({cs.n_configs}, {m})")
    n_exits = np.array([np.asarray(e).reshape(-1, 3).shape[0] for e in exits], dtype=np.int64)
    U = int(n_exits.max())
    estimate = estimate_request(problem, path, out_of_core=out_of_core, n_exits=n_exits)
    estimate.check()                             # before the tables and the map are allocated
    ex = np.zeros((m, U, 3))
    wtab = np.zeros((m, U, n_p, 6))
    utab = np.zeros((m, U, n_p, 3))
    ltab = np.ones((m, U, n_p))
    dtab = np.full((m, U, n_p), np.inf)
    r_all = np.empty((n_p, m, 3))
    thr = collision.environment_threshold(consts["diameter"])
    tracker = Tracker(progress, f"{STAGE}: exit-point tables", m, "cables")
    tracker.report()
    for c in range(m):
        u_pts = np.asarray(exits[c], float).reshape(-1, 3)
        n_u = u_pts.shape[0]
        ex[c, :n_u] = u_pts
        a = np.broadcast_to(u_pts[:, None, None, :], (n_u, n_p, 1, 3))
        g = statics.cable_geometry(a, pos, rot, anchors[c:c + 1])
        r_all[:, c, :] = g.r[0, :, 0, :]
        utab[c, :n_u] = g.unit[:, :, 0, :]
        ltab[c, :n_u] = g.length[:, :, 0]
        wtab[c, :n_u] = statics.wrench_matrix(g.unit, g.r)[:, :, :, 0]
        b = pos[None, :, :] + g.r[:, :, 0, :]
        # only the side of the collision threshold matters to the map (mesh distances are
        # decided, not computed, where they are far from it: rcdpr.constraints.mesh)
        d = collision.environment_min_distance(np.broadcast_to(u_pts[:, None, :], b.shape), b,
                                               problem.environment, decide_below=thr)
        dtab[c, :n_u] = np.broadcast_to(np.asarray(d, float), (n_u, n_p))
        tracker.advance()
    platform = pos[:, None, :] + r_all
    return MapContext(problem=problem, settings=settings, positions=pos, rotations=rot,
                      inverse=inverse, exits=ex, n_exits=n_exits, r=r_all,
                      platform=np.ascontiguousarray(platform), wtab=wtab, utab=utab, ltab=ltab,
                      dtab=dtab, consts=consts, estimate=estimate)


def _cable_cable(ctx: MapContext, inv: np.ndarray) -> np.ndarray:
    """Smallest cable-cable distance (eq. 7) of a chunk, once per distinct exit-point pair.

    The distance between cables ``c1 < c2`` depends only on their exit points; it is computed
    once per distinct pair ``(a_c1, a_c2)`` present in the chunk and min-gathered.

    Parameters
    ----------
    inv : int (nc, m)
        Distinct-exit-point indices of the chunk's configurations.

    Returns
    -------
    ndarray (nc, n_P) [m]
    """
    nc, m = inv.shape
    pairs = list(itertools.combinations(range(m), 2))
    where = np.empty((nc, len(pairs)), dtype=np.int64)
    offset = np.empty(len(pairs), dtype=np.int64)
    A1, A2, C1, C2 = [], [], [], []
    total = 0
    for p, (c1, c2) in enumerate(pairs):
        n2 = int(ctx.n_exits[c2])
        key = inv[:, c1] * n2 + inv[:, c2]
        uniq, w = np.unique(key, return_inverse=True)
        where[:, p] = w.reshape(-1)
        offset[p] = total
        total += uniq.shape[0]
        A1.append(ctx.exits[c1][uniq // n2])
        A2.append(ctx.exits[c2][uniq % n2])
        C1.append(np.full(uniq.shape[0], c1, dtype=np.int64))
        C2.append(np.full(uniq.shape[0], c2, dtype=np.int64))
    D = np.empty((total, ctx.n_points))
    K.pair_distances(np.ascontiguousarray(np.concatenate(A1)), np.ascontiguousarray(np.concatenate(A2)),
                     np.concatenate(C1), np.concatenate(C2), ctx.platform, D)
    out = np.empty((nc, ctx.n_points))
    K.gather_pair_min(D, offset, where, out)
    return out


def compute_chunk(ctx: MapContext, start: int, stop: int) -> dict:
    """Map rows ``start:stop`` (configurations) for every path point.

    Returns
    -------
    dict of (stop - start, n_P) arrays: feasible, capacity_margin, tension_norm,
    position_error, failed (see :class:`rcdpr.mapping.fmap.FeasibilityMap`).
    """
    inv = np.ascontiguousarray(ctx.inverse[start:stop])
    nc, m, n_p = inv.shape[0], ctx.n_cables, ctx.n_points
    c = ctx.consts
    # §3.5.3 -- per (cable, distinct exit point) distances, min-gathered
    denv = np.empty((nc, n_p))
    K.gather_min(ctx.dtab, inv, denv)
    collide = collision.environment_collision(denv, c["diameter"])
    # eq. 7 -- per distinct pair of exit points
    interfere = collision.cable_interference(_cable_cable(ctx, inv), c["diameter"])
    # eq. 19 -- wrench matrices gathered from the per-exit-point columns
    on = set(ctx.settings.constraints)
    if ctx.settings.metrics == "all":
        sel = None  # every pose
        W = np.empty((nc * n_p, 6, m))
        K.gather_wrench(ctx.wtab, inv, W)
    else:
        keep = np.ones((nc, n_p), dtype=bool)
        if "cable_interference" in on:
            keep &= ~interfere
        if "environment_collision" in on:
            keep &= ~collide
        sel = np.flatnonzero(keep.reshape(-1))
        W = np.empty((sel.size, 6, m))
        K.gather_wrench_at(ctx.wtab, inv, sel, W)
    margin_w = (np.asarray(wrench.capacity_margin(W, c["tau_min"], c["tau_max"], c["required"], c["r_g"],
                                                  sign_only=sel is not None),
                           float).reshape(-1) if W.shape[0] else np.zeros(0))
    if sel is None:
        margin = margin_w.reshape(nc, n_p)
        t_rows = None  # tension stage at every pose
        Wt = W
    else:
        margin = np.full(nc * n_p, np.nan)
        margin[sel] = margin_w
        margin = margin.reshape(nc, n_p)
        # culled: tensions / pose error only where F can still be 1
        ok_w = margin_w > 0.0 if "wrench_feasibility" in on else np.ones(sel.size, dtype=bool)
        t_rows = sel[ok_w]
        Wt = W[ok_w]
    del W
    # eqs. 3, 4, 8, 9
    tnorm = np.full(nc * n_p, np.nan)
    perr = np.full(nc * n_p, np.nan)
    pose_ok = np.ones(nc * n_p, dtype=bool)  # not evaluated counts as not violated

    def geometry_of(sub):
        q = sub if t_rows is None else t_rows[sub]
        j, i = np.divmod(q, n_p)
        a = inv[j]  # (k, m)
        cab = np.arange(m)[None, :]
        ii = i[:, None]
        return ctx.r[i], ctx.utab[cab, a, ii], ctx.ltab[cab, a, ii]

    if Wt.shape[0]:
        ts = tension_stage(ctx.problem, Wt, geometry_of, c)
        if t_rows is None:
            tnorm, perr, pose_ok = ts["tension_norm"], ts["position_error"], ts["pose_error_ok"]
        else:
            tnorm[t_rows], perr[t_rows], pose_ok[t_rows] = (ts["tension_norm"], ts["position_error"],
                                                            ts["pose_error_ok"])
    del Wt
    pose_ok = pose_ok.reshape(nc, n_p)
    # a NaN margin (not evaluated) must not set the wrench bit
    margin_for_bits = margin if sel is None else np.where(np.isnan(margin), 1.0, margin)
    failed, feasible = combine(ctx.settings, margin_for_bits, interfere, collide, pose_ok)
    if sel is not None:
        # culled poses already violate a cheap constraint, so F = 0 there anyway; poses that
        # skipped the tension stage for a non-positive margin have F = 0 from the wrench bit.
        feasible = feasible & ~np.isnan(margin)
    return dict(feasible=feasible, capacity_margin=margin, tension_norm=tnorm.reshape(nc, n_p),
                position_error=perr.reshape(nc, n_p), failed=failed)


# --------------------------------------------------------------------------- scheduling
#: Working memory of one (configuration, point) pose in :func:`compute_chunk` [bytes], m = 8:
#: wrench matrix 384, gathered geometry 448, distances / masks / outputs ~300, kernel
#: temporaries; measured peak with chunk 512 on the outer case, rounded up.
BYTES_PER_POSE_PER_CABLE = 300


def auto_chunk_size(n_configs: int, n_points: int, n_cables: int, workers: int,
                    memory_budget: Optional[int] = None) -> int:
    """Configurations per chunk from the available memory (psutil).

    The budget is a quarter of the available memory, at most 1.5 GiB, shared by the
    ``workers`` chunks in flight; chunks are also kept small enough for at least four per
    worker (load balance, progress, resumability).
    """
    if memory_budget is None:
        try:
            import psutil

            avail = int(psutil.virtual_memory().available)
        except Exception:  # pragma: no cover - psutil is a dependency
            avail = 4 << 30
        memory_budget = min(avail // 4, CHUNK_MEMORY_CAP)
    per_config = max(1, n_points * n_cables * BYTES_PER_POSE_PER_CABLE)
    by_memory = max(1, int(memory_budget // (max(1, workers) * per_config)))
    by_balance = max(1, math.ceil(n_configs / (4 * max(1, workers))))
    return int(max(1, min(by_memory, by_balance, n_configs)))


def plan_chunks(n_configs: int, chunk_size: int, done=()) -> list[tuple[int, int]]:
    """Ranges ``[start, stop)`` covering ``0..n_configs`` minus the finished ranges ``done``.

    Finished ranges may come from a run with another chunk size; the gaps between them are
    split into chunks of at most ``chunk_size``.
    """
    if chunk_size < 1:
        raise ProblemError("chunk_size", f"must be >= 1, got {chunk_size}")
    todo = []
    cursor = 0
    for a, b in sorted(done) + [(n_configs, n_configs)]:
        for s in range(cursor, a, chunk_size):
            todo.append((s, min(s + chunk_size, a)))
        cursor = max(cursor, b)
    return todo


def _default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover
        return os.cpu_count() or 1


def _subset(ctx: MapContext, configs: np.ndarray, points: np.ndarray) -> MapContext:
    """The context of the sub-map ``configs x points`` (same kernels, same tables)."""
    return dataclasses.replace(
        ctx, positions=ctx.positions[points], rotations=ctx.rotations[points],
        inverse=np.ascontiguousarray(ctx.inverse[configs]), r=ctx.r[points],
        platform=np.ascontiguousarray(ctx.platform[points]),
        wtab=np.ascontiguousarray(ctx.wtab[:, :, points]),
        utab=np.ascontiguousarray(ctx.utab[:, :, points]),
        ltab=np.ascontiguousarray(ctx.ltab[:, :, points]),
        dtab=np.ascontiguousarray(ctx.dtab[:, :, points]))


#: Path points of the pilot round of :func:`measure_pose_cost` and of its sample when map rows
#: are too long for it (evenly spread).
SAMPLE_POINTS = 64
#: The timing sample grows until its rounds took this long [s] or it cannot grow (ASSUMPTION:
#: 0.15 s. Measured at load 10 on 2 cores with a sample of random configurations at 64 points:
#: the bundled outer map, 4.3-4.8 us/pose estimated, 2.4 us/pose computed, the warm-up and
#: sample 0.7-1.05 s of a 15.9 s map; the 12-cable cell 77-85 us/pose estimated, 45 us/pose
#: computed).
SAMPLE_SECONDS = 0.15
#: Longest the first round of map rows of the timing sample may take by the pilot's measure
#: [s]; longer rows are sampled at :data:`SAMPLE_POINTS` points (ASSUMPTION: 1 s, the delay
#: of an admission verdict on a map that long; the pilot's chunks of one configuration are
#: dominated by fixed costs and overstate a row's time up to ~10x).
SAMPLE_ROW_SECONDS = 1.0
#: Most blocks of consecutive map rows the timing sample spreads over the configurations
#: (ASSUMPTION: 8, chosen between spreading the sample over the configuration order, whose
#: neighbours share exit points and culling, and the map's chunks: each block splits the rest
#: of the map into one more chunk, a few ms of fixed cost: 1.3 ms measured for a one-row
#: chunk of the outer case at load 5).
SAMPLE_BLOCKS = 8


@dataclass
class TimeSample:
    """The timing sample of a map (:func:`measure_pose_cost`).

    Attributes
    ----------
    seconds_per_pose : float
        Wall time per pose [s] with the sample's threads, JIT compilation excluded.
    poses : int
        Poses timed.
    rows : list of (start, stop, dict)
        Map rows ``start:stop`` the sample computed at every path point, as
        :func:`compute_chunk` returns them for the map's own context: finished chunks of the
        map, bit for bit. Empty when map rows were too long for the sample.
    """

    seconds_per_pose: float
    poses: int
    rows: list = field(default_factory=list)

    @property
    def ranges(self) -> list[tuple[int, int]]:
        return [(s, e) for s, e, _ in self.rows]


def measure_pose_cost(ctx: MapContext, workers: int = 1, todo=None, *, seed: int = 0,
                      target_seconds: float = SAMPLE_SECONDS,
                      clock: Callable[[], float] = time.perf_counter) -> TimeSample:
    """Wall time per pose of this map [s], measured on a sample of its own poses, which are
    kept as map rows.

    Everything runs :func:`compute_chunk` on the map's thread pool of ``workers`` threads --
    the kernels, settings, environment and parallelism of the map itself, so the culled
    constraints and the per-m kernel costs are in the figure:

    1. a warm-up compiles all the kernels (JIT time excluded): one configuration at two
       points, culled and with every metric (the serial kernel variants), then every metric
       on a batch of at least the wrench kernels' parallel threshold (their parallel variants);
    2. a pilot round, ``workers`` random configurations at :data:`SAMPLE_POINTS` evenly spread
       path points, starts the thread pools (not timed unless it is the only round) and tells
       how long a map row takes;
    3. the sample. When ``workers`` map rows take at most :data:`SAMPLE_ROW_SECONDS`: up to
       :data:`SAMPLE_BLOCKS` blocks of consecutive configurations at every path point, each
       starting at a stratified random row of ``todo`` (the configuration ranges still to
       compute, default all) and grown within its range by rounds. These are rows of the map
       itself (:attr:`TimeSample.rows`), so the sample costs the map nothing but the warm-up
       and the pilot. Otherwise (long rows): random configurations at the pilot's points,
       discarded, at most an eighth of the map's poses.

    The rounds grow (at most 4x, sized to end near the target) until they took
    ``target_seconds`` together or cannot grow; the cost is their total time over their
    poses.
    """
    n_c, n_p = ctx.n_configs, ctx.n_points
    gaps = _gaps([(0, n_c)] if todo is None else todo)
    if n_c == 0 or n_p == 0 or not gaps:
        return TimeSample(0.0, 0)
    rng = np.random.default_rng(seed)
    points = np.unique(np.linspace(0, n_p - 1, min(n_p, SAMPLE_POINTS)).round().astype(np.intp))
    _warm_up(ctx, points, rng)
    workers = max(1, int(workers))
    k = min(n_c, workers)
    configs = np.sort(rng.choice(n_c, size=k, replace=False))
    pilot = _timed_round(_subset(ctx, configs, points), _split(k, workers), workers, clock)
    row_seconds = pilot / (k * points.size) * n_p
    if workers * row_seconds <= SAMPLE_ROW_SECONDS:
        n_blocks = min(SAMPLE_BLOCKS, max(workers, int(target_seconds / max(row_seconds, 1e-12))))
        return _sample_rows(ctx, _sample_blocks(gaps, n_blocks, rng), workers, target_seconds,
                            clock)
    return _sample_points(ctx, points, k, pilot, workers, rng, target_seconds, clock)


def _warm_up(ctx: MapContext, points: np.ndarray, rng) -> None:
    """JIT compilation of every kernel, not timed: the culled and the all-metrics paths on a
    tiny batch (serial kernel variants), then every metric on a batch large enough for the
    kernels' parallel variants.
    """
    n_c = ctx.n_configs
    every = dataclasses.replace(ctx.settings, metrics="all")
    tiny = _subset(ctx, np.arange(1), points[:2])
    compute_chunk(dataclasses.replace(tiny, settings=every), 0, 1)
    compute_chunk(tiny, 0, 1)
    k_warm = min(n_c, -(-wrench._PARALLEL_MIN_BATCH // points.size))
    big = _subset(ctx, np.sort(rng.choice(n_c, size=k_warm, replace=False)), points)
    compute_chunk(dataclasses.replace(big, settings=every), 0, k_warm)


def _timed_round(ctx: MapContext, chunks, workers: int, clock, on_done=None) -> float:
    """Wall time of ``chunks`` of ``ctx`` on ``workers`` threads [s] (results to ``on_done``)."""
    t0 = clock()
    _run_local(ctx, chunks, workers, on_done or (lambda s, e, res: None), None)
    return clock() - t0


def _split(k: int, workers: int) -> list[tuple[int, int]]:
    """``0..k`` in ``workers`` chunks."""
    step = -(-k // workers)
    return [(s, min(s + step, k)) for s in range(0, k, step)]


def _gaps(ranges) -> list[tuple[int, int]]:
    """Sorted ``ranges`` with adjacent ones joined."""
    out = []
    for s, e in sorted(ranges):
        if s >= e:
            continue
        if out and out[-1][1] == s:
            out[-1] = (out[-1][0], e)
        else:
            out.append((s, e))
    return out


def _sample_blocks(gaps, n_blocks: int, rng) -> list[list[int]]:
    """``[start, limit]`` of up to ``n_blocks`` sample blocks: starts stratified over the rows
    of ``gaps`` (one uniform row in each of ``n_blocks`` equal parts), each block free to grow
    up to the end of its gap or the next block's start.
    """
    sizes = np.array([e - s for s, e in gaps], dtype=np.int64)
    ends = np.cumsum(sizes)
    total = int(ends[-1])
    n = min(n_blocks, total)
    v = np.unique(np.minimum(np.floor((np.arange(n) + rng.random(n)) * (total / n)),
                             total - 1).astype(np.int64))
    g = np.searchsorted(ends, v, side="right")
    starts = [int(gaps[gi][0] + vi - (ends[gi] - sizes[gi])) for gi, vi in zip(g, v)]
    blocks = []
    for b, (gi, s) in enumerate(zip(g, starts)):
        limit = starts[b + 1] if b + 1 < len(starts) and g[b + 1] == gi else gaps[gi][1]
        blocks.append([s, int(limit)])
    return blocks


def _sample_rows(ctx: MapContext, blocks, workers: int, target_seconds: float,
                 clock) -> TimeSample:
    """The sample of map rows (:func:`measure_pose_cost`, 3.): ``blocks`` ``[start, limit]``
    grown by rounds of one chunk per block, the first of one row each. The first round's
    chunks are the smallest, their fixed costs a large part of their time: it is timed only
    when no round follows.
    """
    first = [b[0] for b in blocks]
    parts = {}                                   # chunk start -> arrays
    each, total_t, total_n, rounds = 1, 0.0, 0, 0
    while True:
        chunks = [(c, min(c + each, limit)) for c, limit in blocks if c < limit]
        got = {}
        elapsed = _timed_round(ctx, chunks, workers, clock,
                               lambda s, e, res: got.__setitem__(s, res))
        parts.update(got)
        for b in blocks:
            if b[0] < b[1]:
                b[0] = min(b[0] + each, b[1])
        done = all(c >= limit for c, limit in blocks)
        rounds += 1
        if rounds > 1 or done:
            total_t += elapsed
            total_n += sum(e - s for s, e in chunks) * ctx.n_points
        if total_t >= target_seconds or done:
            break
        grow = (target_seconds - total_t) / max(elapsed, 1e-9)
        each = int(max(each + 1, each * min(4.0, grow)))
    rows = []
    for s, (e, _) in zip(first, blocks):
        pieces = [parts[q] for q in sorted(q for q in parts if s <= q < e)]
        rows.append((s, e, pieces[0] if len(pieces) == 1 else
                     {name: np.concatenate([p[name] for p in pieces]) for name in pieces[0]}))
    return TimeSample(total_t / total_n, int(total_n), rows)


def _sample_points(ctx: MapContext, points, k: int, elapsed: float, workers: int, rng,
                   target_seconds: float, clock) -> TimeSample:
    """The sample of random configurations at ``points`` (:func:`measure_pose_cost`, 3.),
    continuing the pilot (``k`` configurations, ``elapsed`` seconds).
    """
    n_c, n_p = ctx.n_configs, ctx.n_points
    cap = max(n_c * n_p // 8, k * points.size)
    total_t, total_n = 0.0, 0
    first = True
    while True:
        done = k >= n_c or 4 * k * points.size > cap
        if not first or done:       # the pilot also starts the thread pools: not counted
            total_t, total_n = total_t + elapsed, total_n + k * points.size
        first = False
        if total_t >= target_seconds or done:
            return TimeSample(total_t / total_n, int(total_n))
        # the next round sized to end near the target (at most 4x: a round is never long)
        grow = (target_seconds - total_t) / max(elapsed, 1e-9)
        k = int(min(n_c, max(k + 1, k * min(4.0, grow))))
        configs = np.sort(rng.choice(n_c, size=k, replace=False))
        elapsed = _timed_round(_subset(ctx, configs, points), _split(k, workers), workers, clock)


def _run_local(ctx, chunks, workers, on_done, should_cancel):
    if workers <= 1:
        for s, e in chunks:
            if should_cancel is not None and should_cancel():
                raise Cancelled("feasibility map computation cancelled")
            on_done(s, e, compute_chunk(ctx, s, e))
        return
    lock = threading.Lock()
    it = iter(chunks)
    cancelled = threading.Event()
    with cf.ThreadPoolExecutor(max_workers=workers, thread_name_prefix="rcdpr-map") as pool:
        pending = {}

        def submit_next():
            if cancelled.is_set():
                return
            if should_cancel is not None and should_cancel():
                cancelled.set()
                return
            try:
                s, e = next(it)
            except StopIteration:
                return
            pending[pool.submit(compute_chunk, ctx, s, e)] = (s, e)

        for _ in range(workers):
            submit_next()
        while pending:
            done, _ = cf.wait(list(pending), return_when=cf.FIRST_COMPLETED)
            for fut in done:
                s, e = pending.pop(fut)
                res = fut.result()
                with lock:
                    on_done(s, e, res)
                submit_next()
    if cancelled.is_set():
        raise Cancelled("feasibility map computation cancelled")


def _run_dask(ctx, chunks, scheduler, workers, on_done, should_cancel):
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler == "local":
        cluster = LocalCluster(n_workers=max(1, workers), threads_per_worker=1, processes=True,
                               dashboard_address=None, host="127.0.0.1")
        client = Client(cluster)
    else:
        client = Client(scheduler, timeout="10s")
    try:
        ctx_f = client.scatter(ctx, broadcast=True)
        futs = {client.submit(compute_chunk, ctx_f, s, e, pure=False): (s, e) for s, e in chunks}
        ac = as_completed(list(futs))
        for fut in ac:
            s, e = futs[fut]
            on_done(s, e, fut.result())
            fut.release()
            if should_cancel is not None and should_cancel():
                client.cancel([f for f in futs if not f.done()])
                raise Cancelled("feasibility map computation cancelled")
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def compute_map(problem, path=None, *, chunk_size: Optional[int] = None, workers: Optional[int] = None,
                scheduler: Optional[str] = None, progress: Optional[Callable[[float, float], None]] = None,
                should_cancel: Optional[Callable[[], bool]] = None, store=None,
                settings: Optional[MapSettings] = None,
                out_of_core: Optional[bool] = None,
                on_estimate: Optional[Callable[[admission.RequestEstimate], None]] = None,
                estimate: bool = True, key: Optional[str] = None) -> FeasibilityMap:
    """Feasibility map ``F[j, i]`` (Definition 1, eq. 10) of every configuration and path point.

    Parameters
    ----------
    problem : rcdpr.model.Problem
    path : rcdpr.path.Path or PathSpec, optional
        Default the problem's path (:func:`resolve_path`).
    chunk_size : int, optional
        Configurations per chunk; default :func:`auto_chunk_size` (available memory), capped
        by the time estimate at :data:`CHUNK_SECONDS` a chunk.
    workers : int, optional
        Chunks computed concurrently (threads locally, processes for ``scheduler="local"``);
        default all usable cores.
    scheduler : str, optional
        None: this process. ``"local"``: a ``dask.distributed.LocalCluster`` of ``workers``
        processes on loopback. ``"tcp://HOST:PORT"``: an existing dask scheduler (its workers
        must be able to import ``rcdpr``).
    progress : rcdpr.progress.ProgressCallback, optional
        Reports the exit-point tables (per cable) and the map (stage :data:`STAGE`,
        configurations done, after every finished chunk; a resumed map starts at its
        finished configurations, every map at the rows of its time sample).
    should_cancel : callable() -> bool, optional
        Polled between chunks; when it returns True the computation stops with
        :class:`rcdpr.errors.Cancelled`. Finished chunks stay in the store's work directory
        (so a rerun resumes); no map is stored.
    store : rcdpr.mapping.store.MapStore, optional
        Load the map if cached; persist finished chunks and the final map.
    settings : MapSettings, optional
    out_of_core : bool, optional
        Assemble the map on disk in the store (:class:`rcdpr.mapping.store.DiskAssembly`)
        instead of in memory: the finished chunks are written into the store's files and the
        map is returned as read-only memmaps, equal bit for bit. Default: with a store, when
        the in-memory map would exceed half the memory budget
        (:func:`rcdpr.admission.map_fits_in_memory`); never without a store.
    on_estimate : callable(rcdpr.admission.RequestEstimate), optional
        Called with the request's estimate, its map time measured, before the first chunk
        (the CLI prints it).
    estimate : bool
        Measure the time estimate (:func:`measure_pose_cost`) and refuse the map when it
        exceeds :func:`rcdpr.admission.time_limit` (:class:`rcdpr.admission.AdmissionError`);
        False skips both (the sample's rows are rows of the map, its warm-up and pilot cost
        a few milliseconds plus the kernels' compilation).
    key : str, optional
        The map key of ``(problem, path, settings)`` when the caller has looked the store up
        already (:func:`rcdpr.mapping.lookup.cached_map`): the map is computed without
        computing the key or reading the store again.

    Returns
    -------
    FeasibilityMap
        With ``key`` and ``meta`` (timings, cache_hit, chunks_computed, chunks_resumed, ...).
    """
    t0 = time.perf_counter()
    if key is None:
        path, settings, key, cached = cached_map(problem, path, settings, store)
        if cached is not None:
            return cached
    else:
        path = resolve_path(problem, path)
        settings = MapSettings() if settings is None else settings
    workers, out_of_core = _checked_run(problem, path, scheduler, workers, out_of_core, store)
    ctx = prepare(problem, path, settings, out_of_core=out_of_core, progress=progress)
    t_prep = time.perf_counter() - t0
    auto_chunks = chunk_size is None
    chunk_size = _checked_chunk_size(ctx, chunk_size, workers)
    assembly = _Assembly(ctx, key, store, out_of_core)
    estimated = None
    t1 = time.perf_counter()
    try:
        resumed = assembly.resume()
        n_done = sum(e - s for s, e in resumed)
        chunks = plan_chunks(ctx.n_configs, chunk_size, resumed)
        if chunks and should_cancel is not None and should_cancel():
            raise Cancelled("feasibility map computation cancelled")
        sampled = []
        if chunks and estimate:
            estimated, sample = _time_estimate(ctx, chunks, workers, n_done,
                                               on_estimate)
            if auto_chunks:
                chunk_size = _chunk_size_by_time(chunk_size, estimated)
            sampled = sample.rows                # finished map rows: not computed again
            chunks = plan_chunks(ctx.n_configs, chunk_size, resumed + sample.ranges)
            t1 = time.perf_counter()
        if chunks or sampled:
            _run_chunks(ctx, chunks, assembly, scheduler, workers, progress, should_cancel, n_done,
                        sampled)
    finally:
        assembly.close()
    seconds = {"prepare_seconds": t_prep, "compute_seconds": time.perf_counter() - t1,
               "seconds": time.perf_counter() - t0}
    return assembly.finish(_map_meta(ctx, scheduler, workers, chunk_size, len(assembly.computed),
                                     len(resumed), seconds, estimated))


# --------------------------------------------------------------------------- parts of compute_map
def _checked_run(problem, path, scheduler, workers, out_of_core, store) -> tuple[int, bool]:
    """``(workers, out_of_core)`` of a map run, checked (:class:`ProblemError` naming the
    argument); ``out_of_core`` None: with a store, when the map would not fit in memory.
    """
    if scheduler is not None and not isinstance(scheduler, str):
        raise ProblemError("scheduler", "expected None, 'local' or 'tcp://HOST:PORT'")
    workers = _default_workers() if workers is None else int(workers)
    if workers < 1:
        raise ProblemError("workers", f"must be >= 1, got {workers}")
    if out_of_core is None:
        out_of_core = store is not None and not admission.map_fits_in_memory(
            problem.configurations().n_configs, len(path.positions), CELL_BYTES)
    if out_of_core and store is None:
        raise ProblemError("out_of_core", "an out-of-core map is assembled in a map store; "
                                          "give store=")
    return workers, bool(out_of_core)


def _checked_chunk_size(ctx: MapContext, chunk_size: Optional[int], workers: int) -> int:
    """The given chunk size, checked, or :func:`auto_chunk_size` of the map."""
    if chunk_size is None:
        chunk_size = auto_chunk_size(ctx.n_configs, ctx.n_points, ctx.n_cables, workers)
    chunk_size = int(chunk_size)
    if chunk_size < 1:
        raise ProblemError("chunk_size", f"must be >= 1, got {chunk_size}")
    return chunk_size


def _time_estimate(ctx: MapContext, todo, workers: int, n_done: int,
                   on_estimate) -> tuple[admission.RequestEstimate, TimeSample]:
    """The request's estimate with the map's time and the sample it was measured on.

    The time is the poses still to compute (the sample's among them) x the per-pose wall time
    measured on a sample of the configuration ranges ``todo`` (:func:`measure_pose_cost`) with
    ``workers`` threads. A dask cluster is assumed as fast as that thread pool (ASSUMPTION: a
    ``"local"`` cluster of ``workers`` processes on this machine is; a remote cluster of more
    or faster workers is faster, so the estimate bounds it from above). A one-thread sample
    would overstate a 2-process local cluster's map 5x on an idle machine (7.6 against 1.4
    us/pose on the 10 cm outer case). The estimate is
    handed to ``on_estimate``, then refused above the time limit
    (:meth:`rcdpr.admission.RequestEstimate.check_time`): the sample's rows are written into
    the map only after that, so a refused map leaves nothing.
    """
    sample = measure_pose_cost(ctx, workers, todo)
    estimated = ctx.estimate.with_time(sample.seconds_per_pose, sample.poses, workers,
                                       n_configs=ctx.n_configs - n_done)
    if on_estimate is not None:
        on_estimate(estimated)
    estimated.check_time()
    return estimated, sample


def _chunk_size_by_time(chunk_size: int, estimated: admission.RequestEstimate) -> int:
    """``chunk_size`` capped so that a chunk takes about :data:`CHUNK_SECONDS` on one thread
    (progress reported and cancellation polled every few seconds).
    """
    spp = estimated.seconds_per_pose
    if not spp or spp <= 0:
        return chunk_size
    by_time = max(1, int(CHUNK_SECONDS / (spp * estimated.workers * estimated.n_points)))
    return min(chunk_size, by_time)


class _Assembly:
    """Where the finished chunks of a map go: its arrays in memory (with a store, also its
    work directory, so that a rerun resumes) or, out of core, the store's files
    (:class:`rcdpr.mapping.store.DiskAssembly`).
    """

    def __init__(self, ctx: MapContext, key: str, store, out_of_core: bool):
        n_c, n_p = ctx.n_configs, ctx.n_points
        self.key, self.store, self.n_configs, self.n_points = key, store, n_c, n_p
        self.disk = store.open_assembly(key, n_c, n_p) if out_of_core else None
        self.out = None if self.disk is not None else {
            name: np.zeros((n_c, n_p), dtype=dtype) for name, dtype in FeasibilityMap.FIELDS.items()}
        #: ``(start, stop)`` of the chunks written by this run
        self.computed: list[tuple[int, int]] = []

    def resume(self) -> list[tuple[int, int]]:
        """The ranges an earlier run finished (in memory: loaded from the work directory;
        an unreadable or overlapping chunk is left to recompute).
        """
        if self.disk is not None:
            return self.disk.done_ranges()
        done = []
        if self.store is None:
            return done
        for s, e in self.store.finished_chunks(self.key):
            if e > self.n_configs or s >= e or any(s < b and a < e for a, b in done):
                continue
            arrays = self.store.load_chunk(self.key, s, e, self.n_points)
            if arrays is None:
                continue
            for name, a in arrays.items():
                self.out[name][s:e] = a
            done.append((s, e))
        return done

    def write(self, s: int, e: int, res: dict) -> None:
        """Rows ``s:e`` of the map (:func:`compute_chunk`'s arrays)."""
        if self.disk is not None:
            self.disk.write(s, e, res)           # rows into the store's files, then journal
        else:
            for name in self.out:
                self.out[name][s:e] = res[name]
            if self.store is not None:
                self.store.save_chunk(self.key, s, e, res)
        self.computed.append((s, e))

    def close(self) -> None:
        if self.disk is not None:
            self.disk.close()

    def finish(self, meta: dict) -> FeasibilityMap:
        """The map, stored under its key with a store (the work directory cleared)."""
        if self.disk is not None:
            fmap = self.disk.finish(meta)        # checksums, manifest, <key>.npyd
            self.store.clear_work(self.key)
            return fmap
        fmap = FeasibilityMap(**self.out, key=self.key, meta=meta)
        if self.store is not None:
            self.store.save(fmap, self.key)
            self.store.clear_work(self.key)
        return fmap


def _run_chunks(ctx: MapContext, chunks, assembly: _Assembly, scheduler, workers: int,
                progress, should_cancel, n_done: int, finished=()) -> None:
    """Compute ``chunks`` into ``assembly`` (locally or on dask), after writing the
    ``finished`` ones (``(start, stop, arrays)``: the time sample's rows), reporting each chunk
    as progress of :data:`STAGE`. The ``n_done`` resumed configurations and the finished rows
    count as done from the start (the ETA is the rate of ``chunks``).
    """
    for s, e, res in finished:
        assembly.write(s, e, res)
        n_done += e - s
    prog = Tracker(progress, STAGE, ctx.n_configs, "configurations", done=n_done)
    prog.report()
    if not chunks:
        return

    def on_done(s, e, res):
        assembly.write(s, e, res)
        prog.advance(e - s)

    if scheduler is None:
        _run_local(ctx, chunks, workers, on_done, should_cancel)
    else:
        _run_dask(ctx, chunks, scheduler, workers, on_done, should_cancel)


def _map_meta(ctx: MapContext, scheduler, workers: int, chunk_size: int, n_computed: int,
              n_resumed: int, seconds: dict, estimated) -> dict:
    """The map's ``meta``; ``seconds``: its ``prepare_seconds``, ``compute_seconds`` and
    ``seconds`` (the whole call).
    """
    settings = ctx.settings
    return {
        "case": getattr(ctx.problem, "name", None),
        "n_configs": ctx.n_configs, "n_points": ctx.n_points, "n_cables": ctx.n_cables,
        "parameter_names": list(getattr(ctx.problem.configurations(), "parameter_names", ())),
        "settings": settings.as_dict(),
        "kernel_version": kernel_version(),
        "backend": "local" if scheduler is None else ("dask-local" if scheduler == "local" else "dask"),
        "workers": workers, "chunk_size": chunk_size,
        "chunks_computed": n_computed, "chunks_resumed": n_resumed,
        **seconds, "cache_hit": False,
        "estimated_seconds": None if estimated is None else estimated.seconds,
        "metrics_where": ("every pose" if settings.metrics == "all"
                          else "margin where interference and environment pass, tensions and pose "
                               "error where the margin is also > 0"),
    }
