"""The cache lookup of a feasibility map, without the engine (paper §3.6).

:func:`cached_map` is the first step of :func:`rcdpr.mapping.engine.compute_map` and what a
command calls before deciding to compute: it needs only the map key and the store, so a cache
hit never imports the compiled kernels (numba, ~0.5 s of every command).
"""

from __future__ import annotations

import time
from typing import Optional

from rcdpr.mapping.key import MapSettings, map_key, resolve_path

__all__ = ["cached_map", "expected_shape", "check_map_shape"]


def expected_shape(problem, path) -> tuple[int, int]:
    """(n_configs, n_points) of the feasibility map of ``problem`` on ``path`` (a Path)."""
    return len(problem.configurations()), len(path.positions)


def check_map_shape(fmap, problem, path=None, field: str = "map") -> None:
    """Refuse a map (from a file the user named) whose shape is not the problem's.

    Raises
    ------
    ProblemError
        ``field``: the map has another number of configurations or path points.
    """
    from rcdpr.errors import ProblemError
    want = expected_shape(problem, resolve_path(problem, path))
    got = tuple(int(x) for x in fmap.feasible.shape)
    if got != want:
        raise ProblemError(field, f"the map is {got[0]:,} configurations x {got[1]:,} path "
                                  f"points, but case {problem.name!r} has {want[0]:,} x "
                                  f"{want[1]:,}; compute the map of this case (rcdpr map)")


def cached_map(problem, path=None, settings: Optional[MapSettings] = None, store=None):
    """Key of the map of ``problem`` and the stored map, if any.

    Parameters
    ----------
    problem : rcdpr.model.Problem
    path : rcdpr.path.Path, optional
        Default the problem's own (:func:`rcdpr.mapping.key.resolve_path`).
    settings : MapSettings, optional
    store : rcdpr.mapping.store.MapStore, optional

    Returns
    -------
    (path, settings, key, fmap or None)
        ``fmap`` is the stored map with ``meta["cache_hit"] = True`` and
        ``meta["load_seconds"]`` (key + load time [s]); None without a store or on a miss.
    """
    t0 = time.perf_counter()
    settings = MapSettings() if settings is None else settings
    path = resolve_path(problem, path)
    key = map_key(problem, path, settings)
    cached = store.load(key, shape=expected_shape(problem, path)) if store is not None else None
    if cached is not None:
        cached.meta["cache_hit"] = True
        cached.meta["load_seconds"] = time.perf_counter() - t0
    return path, settings, key, cached
