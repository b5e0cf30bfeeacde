"""Where a command's feasibility map comes from: the one map store of the CLI (paper §3.6).

``rcdpr map`` and ``rcdpr plan`` (and the ROS feasibility node, parameter ``cache_dir``) share
the content-addressed :class:`rcdpr.mapping.store.MapStore`. The store directory is chosen in
one place, :func:`rcdpr.mapping.store.default_root` (``$RCDPR_CACHE``, else
``~/.cache/rcdpr/maps``), overridden per command by ``--cache-dir``; ``--no-cache`` neither
reads nor writes it. Every command prints one line saying where its map came from
(:func:`origin`): computed and stored, a cache hit, computed without the store, or read from a
file.

Nothing heavy is imported here: the engine (numba kernels) only when a map is computed.
"""

from __future__ import annotations

HELP_CACHE_DIR = "map store directory (default: $RCDPR_CACHE or ~/.cache/rcdpr/maps)"


def add_store_arguments(parser) -> None:
    """``--cache-dir DIR`` and ``--no-cache`` (the same for every command)."""
    parser.add_argument("--cache-dir", default=None, metavar="DIR", help=HELP_CACHE_DIR)
    parser.add_argument("--no-cache", action="store_true",
                        help="neither read nor write the map store (compute the map)")


def store_from(args):
    """The :class:`~rcdpr.mapping.store.MapStore` of the parsed ``args``; None for ``--no-cache``."""
    if getattr(args, "no_cache", False):
        return None
    from rcdpr.mapping.store import MapStore

    return MapStore(getattr(args, "cache_dir", None))   # None: default_root()


def origin(fmap, store) -> str:
    """One line: where ``fmap`` (from :func:`rcdpr.mapping.engine.compute_map`) came from."""
    meta = fmap.meta
    if store is None:
        return f"map: computed in {meta.get('seconds', float('nan')):.2f} s (map store not used)"
    where = store.file_for(fmap.key)
    if meta.get("cache_hit"):
        return f"map: cache hit {where} (loaded in {meta.get('load_seconds', float('nan')):.2f} s)"
    return f"map: computed in {meta.get('seconds', float('nan')):.2f} s and stored at {where}"


def obtain_map(problem, args, **compute_kw):
    """Load the map of ``problem`` from the store of ``args`` or compute (and store) it.

    Returns ``(fmap, store)``; prints :func:`origin`. ``compute_kw`` go to
    :func:`rcdpr.app.maps.obtain_map` (path, settings, chunk size, workers, progress, ...).
    """
    from rcdpr.app.maps import obtain_map as obtain

    store = store_from(args)
    fmap = obtain(problem, store, compute_kw.pop("settings", None), compute_kw.pop("path", None),
                  **compute_kw)
    print(origin(fmap, store))
    return fmap, store
