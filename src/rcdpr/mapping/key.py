"""The identity of a feasibility map (paper §3.6): settings, kernel version and content key.

A map is fully determined by

* ``problem.canonical()`` -- robot, layout (hence every configuration), task, environment;
* the discretized path arrays (positions and rotations, exact bytes);
* the constraint settings (:class:`MapSettings`);
* the code that computed it (:func:`kernel_version`: package version, :data:`KERNEL_VERSION`
  and a hash of the source files of :data:`KERNEL_MODULES`).

:func:`key_material` is that description as one JSON-able dict and :func:`map_key` the
SHA-256 of its canonical JSON text. The store files maps under this key, the nodes send it in
their messages and plans cite it. Everything here is plain data: no computation, no files.
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import importlib.util
import json
import math
import os
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

import rcdpr
from rcdpr.constraints.evaluate import ConstraintSettings
from rcdpr.errors import ProblemError

__all__ = ["MapSettings", "KERNEL_VERSION", "KERNEL_MODULES", "kernel_version", "jsonable",
           "resolve_path", "key_material", "map_key"]

#: Version of the map engine's arithmetic; part of every map key (bump on any change of results).
KERNEL_VERSION = "feasibility-2"

#: Modules (under ``rcdpr.``) whose source the numbers of a map depend on; their source hash is
#: part of :func:`kernel_version`, so that any edit of a kernel invalidates the cached maps.
KERNEL_MODULES = ("constraints.statics", "constraints.wrench", "constraints._wrench_kernels",
                  "constraints.stiffness", "constraints._stiffness_kernels",
                  "constraints.collision", "constraints._collision_kernels",
                  "constraints.mesh", "constraints._mesh_kernels",
                  "constraints.evaluate", "constraints.validation", "mapping.engine",
                  "mapping._kernels", "model.expr", "model.fields", "model.pose", "model.robot",
                  "model.layout", "model.task", "model.environment", "model.problem",
                  "model._winding_kernel", "model.mesh_bodies", "model.mesh_file",
                  "model._mesh_tree")

_METRICS = ("all", "culled")


@dataclass(frozen=True)
class MapSettings(ConstraintSettings):
    """Constraint settings of a map (part of its key).

    Attributes
    ----------
    constraints : tuple of str
        Enforced constraints (see :class:`rcdpr.constraints.evaluate.ConstraintSettings`).
    metrics : {"culled", "all"}
        Where the capacity margin and the tension / pose-error stage run: only where they can
        still make ``F = 1`` (default), or at every pose (see :mod:`rcdpr.mapping.engine`).
    """

    metrics: str = "culled"

    def __post_init__(self):
        super().__post_init__()
        if self.metrics not in _METRICS:
            raise ProblemError("settings.metrics", f"expected one of {list(_METRICS)}, got {self.metrics!r}")

    def as_dict(self) -> dict:
        return {"constraints": list(self.constraints), "metrics": self.metrics}


@functools.lru_cache(maxsize=None)
def _source_digest() -> str:
    # The files are found without importing them (importing the kernels loads numba, ~0.5 s
    # of every cache hit); only the parent packages are imported.
    h = hashlib.sha256()
    for name in KERNEL_MODULES:
        try:
            spec = importlib.util.find_spec(f"rcdpr.{name}")
            with open(spec.origin, "rb") as fh:
                src = fh.read()
        except (ImportError, AttributeError, OSError, TypeError):
            src = b"<missing>"
        h.update(name.encode() + b"\0" + hashlib.sha256(src).digest())
    return h.hexdigest()[:16]


def kernel_version() -> str:
    """Version string of every kernel a map depends on (part of the map key).

    ``rcdpr-<version>/<KERNEL_VERSION>/src-<hash>``: the package version, :data:`KERNEL_VERSION`
    and a hash of the source files of :data:`KERNEL_MODULES` (so a changed kernel never serves
    a stale cached map).
    """
    return f"rcdpr-{rcdpr.__version__}/{KERNEL_VERSION}/src-{_source_digest()}"


_current_kernel_version = kernel_version  # key_material's parameter shadows the name


def jsonable(obj: Any) -> Any:
    """``obj`` as plain JSON values: dicts (string keys), lists, str, int, float, bool, None.

    numpy arrays become (nested) lists, numpy scalars Python scalars, tuples lists, paths
    strings. The one rule for non-finite floats: NaN and +-infinity become ``None`` (JSON
    ``null``; ``json`` would otherwise write the non-standard ``NaN`` / ``Infinity``). Map keys
    never meet one (every number of a validated problem is finite), plan files write ``null``.

    Raises
    ------
    TypeError
        For any other type (so that nothing is hashed or written by an unstable ``repr``).
    """
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return jsonable(obj.item())
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, (str, int, bool)) or obj is None:
        return obj
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    raise TypeError(f"cannot write an object of type {type(obj).__name__} as JSON")


def resolve_path(problem, path=None):
    """The discretized path of a map: ``path`` if given (validated), else the problem's own.

    Parameters
    ----------
    problem : rcdpr.model.Problem
    path : rcdpr.path.Path, optional
        Any object with ``positions`` (n_P >= 1, 3) [m] and ``rotations`` (n_P, 3, 3);
        default ``problem.discretized_path()``.

    Raises
    ------
    ProblemError
        Naming the bad field (``path``, ``path.positions``, ``path.rotations``).
    """
    if path is None:
        return problem.discretized_path()
    if not (hasattr(path, "positions") and hasattr(path, "rotations")):
        raise ProblemError("path", "expected a discretized path with positions and rotations "
                                   "(e.g. problem.discretized_path())")
    pos = np.asarray(path.positions, float)
    rot = np.asarray(path.rotations, float)
    if pos.ndim != 2 or pos.shape[1] != 3 or pos.shape[0] < 1:
        raise ProblemError("path.positions", f"expected shape (n_P >= 1, 3), got {pos.shape}")
    if rot.shape != (pos.shape[0], 3, 3):
        raise ProblemError("path.rotations", f"expected shape ({pos.shape[0]}, 3, 3), got {rot.shape}")
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(rot))):
        raise ProblemError("path", "contains NaN or infinite values")
    return path


def _array_digest(a) -> str:
    a = np.ascontiguousarray(np.asarray(a, dtype=np.float64))
    h = hashlib.sha256()
    h.update(str(a.shape).encode())
    h.update(a.tobytes())
    return h.hexdigest()


def key_material(problem, path=None, settings: Optional[MapSettings] = None,
                 kernel_version: Optional[str] = None) -> dict:
    """Everything a map depends on, as one JSON-able dict (the preimage of :func:`map_key`).

    Parameters
    ----------
    problem : rcdpr.model.Problem
    path : rcdpr.path.Path, optional
        The discretized path: ``positions`` (n_P, 3) [m], ``rotations`` (n_P, 3, 3); default
        ``problem.discretized_path()``.
    settings : MapSettings, optional
        Constraint settings; default ``MapSettings()``.
    kernel_version : str, optional
        Default :func:`kernel_version`.
    """
    path = resolve_path(problem, path)
    settings = MapSettings() if settings is None else settings
    kv = _current_kernel_version() if kernel_version is None else kernel_version
    # The path is hashed from its discretized arrays; what the canonical form says about the
    # path spec is redundant with them and left in (harmless).
    return {
        "problem": jsonable(problem.canonical()),
        "path": {
            "positions": _array_digest(path.positions),
            "rotations": _array_digest(path.rotations),
        },
        "settings": jsonable(settings.as_dict()),
        "kernel_version": str(kv),
    }


def map_key(problem, path=None, settings: Optional[MapSettings] = None,
            kernel_version: Optional[str] = None) -> str:
    """SHA-256 content hash of everything the feasibility map depends on.

    Parameters
    ----------
    problem, path, settings, kernel_version
        See :func:`key_material`.

    Returns
    -------
    str
        64 hexadecimal digits.
    """
    return content_hash(key_material(problem, path, settings, kernel_version))


def content_hash(material, allow_nan: bool = False) -> str:
    """SHA-256 (64 hex digits) of ``material`` (JSON values) as canonical JSON: sorted keys,
    no whitespace, UTF-8; non-finite floats refused unless ``allow_nan``. The one canonical
    hash of the map key, the robot id and the plan cache.
    """
    text = json.dumps(material, sort_keys=True, separators=(",", ":"), allow_nan=allow_nan)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()
