"""Plans on disk (JSON, YAML) and feasibility maps as ``.npz`` (``rcdpr map`` -> ``rcdpr plan --map``).

The JSON of a plan contains every path point's assigned configuration (``assignment``), so
that the plan can be re-checked against the map independently of this code.
Files are written atomically (temporary file in the same directory, then ``os.replace``).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from rcdpr.atomic import atomic_path, atomic_write_text
from rcdpr.errors import ProblemError
from rcdpr.mapping.fmap import FeasibilityMap
from rcdpr.mapping.key import jsonable


def plan_dict(plan) -> dict:
    """JSON-able dictionary of a :class:`rcdpr.planning.Plan` (:meth:`~rcdpr.planning.Plan.to_dict`)."""
    return jsonable(plan.to_dict())


def load_plan(path):
    """The :class:`rcdpr.planning.Plan` of a plan file (:func:`read_plan`, then
    :meth:`rcdpr.planning.Plan.from_dict`); errors name the file or the field.
    """
    from rcdpr.planning.result import Plan

    return Plan.from_dict(read_plan(path))


def write_plan(plan, out_dir, stem: str = "plan") -> dict:
    """Write ``<stem>.json`` and ``<stem>.yaml`` into ``out_dir``; returns ``{fmt: path}``."""
    import yaml

    from rcdpr.model.files import output_file
    out = Path(out_dir)
    pj, py = output_file(out, f"{stem}.json", "stem"), output_file(out, f"{stem}.yaml", "stem")
    out.mkdir(parents=True, exist_ok=True)
    d = plan_dict(plan)
    atomic_write_text(pj, json.dumps(d, indent=1))
    atomic_write_text(py, yaml.safe_dump(d, sort_keys=False))
    return {"json": pj, "yaml": py}


def read_plan(path) -> dict:
    """Read a plan written by :func:`write_plan` (JSON or YAML) as a dictionary.

    Parsed strictly: YAML through :func:`rcdpr.parsing.load_yaml` (duplicate keys,
    nesting depth, alias expansion bounded), JSON refusing duplicate keys and nesting too deep
    for the parser; every failure is a :class:`~rcdpr.errors.ProblemError` naming the file.
    """
    from rcdpr.parsing import load_yaml, read_text_file

    p = Path(path)
    text = read_text_file(p, str(p))
    if p.suffix in (".yaml", ".yml"):
        data = load_yaml(text, str(p))
    else:
        try:
            data = json.loads(text, object_pairs_hook=_unique_keys)
        except json.JSONDecodeError as exc:
            raise ProblemError(str(p), f"JSON syntax error at line {exc.lineno}, column "
                                       f"{exc.colno}: {exc.msg}") from None
        except _DuplicateKey as exc:
            raise ProblemError(str(p), f"JSON error: duplicate key {exc.args[0]!r}") from None
        except RecursionError:
            raise ProblemError(str(p), "JSON nested too deeply") from None
    if not isinstance(data, dict):
        raise ProblemError(str(p), f"a plan must be a mapping, got {type(data).__name__}")
    return data


class _DuplicateKey(ValueError):
    """A JSON object with a key twice (:func:`_unique_keys`)."""


def _unique_keys(pairs):
    """``object_pairs_hook`` of :func:`read_plan`: a JSON object with a key twice is an error."""
    out = {}
    for k, v in pairs:
        if k in out:
            raise _DuplicateKey(k)
        out[k] = v
    return out


class ArrayConfigurationSet:
    """Minimal configuration set from arrays (duck-typed like ``rcdpr.model.ConfigurationSet``).

    Parameters
    ----------
    exit_points : array_like, shape (n_configs, m, 3)
        Exit points [m].
    parameter_names : sequence of str, optional
    parameter_array : array_like, shape (n_configs, n_v), optional
    """

    def __init__(self, exit_points, parameter_names=(), parameter_array=None):
        self._ep = np.asarray(exit_points, dtype=float)
        if self._ep.ndim != 3 or self._ep.shape[2] != 3:
            raise ProblemError("exit_points", f"expected shape (n_configs, m, 3), got "
                               f"{self._ep.shape}")
        self.parameter_names = tuple(str(n) for n in parameter_names)
        n = self._ep.shape[0]
        self._par = (np.zeros((n, 0)) if parameter_array is None
                     else np.asarray(parameter_array, dtype=float).reshape(n, -1))
        if self._par.shape[1] != len(self.parameter_names):
            raise ProblemError("parameter_array", "needs one column per parameter name")
        self.n_configs, self.n_cables = n, self._ep.shape[1]

    def exit_points(self, indices=None):
        return self._ep if indices is None else self._ep[np.asarray(indices, dtype=np.intp)]

    def parameters(self, index: int) -> dict:
        return {n: float(v) for n, v in zip(self.parameter_names, self._par[int(index)])}


def save_map(path, fmap: FeasibilityMap, configurations=None) -> str:
    """Write a map as ``.npz`` (atomic, parent directories created); returns the file name.

    The file holds the arrays of :attr:`FeasibilityMap.FIELDS` (uncompressed: the outer map is
    written in a fraction of a second), ``key`` (0-d string, the map's content key, if it has
    one; :func:`map_file_key`), and, if ``configurations`` is given,
    ``exit_points`` (n_configs, m, 3) [m], ``parameter_names`` and ``parameter_array``
    (n_configs, n_v), so that :func:`load_map` can rebuild the configuration set.
    """
    arrays = {k: np.asarray(getattr(fmap, k), dtype=t) for k, t in FeasibilityMap.FIELDS.items()}
    if fmap.key is not None:
        arrays["key"] = np.array(str(fmap.key))
    if configurations is not None:
        idx = np.arange(fmap.n_configs)
        arrays["exit_points"] = np.asarray(configurations.exit_points(idx), float)
        names = tuple(configurations.parameter_names)
        arrays["parameter_names"] = np.array(names, dtype=str)
        arrays["parameter_array"] = np.array(
            [[configurations.parameters(int(i))[n] for n in names] for i in idx], float
        ).reshape(len(idx), len(names))
    file = os.fspath(path)
    with atomic_path(file, ".npz", make_parents=True) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)
    return file


def map_file_key(path):
    """The content key recorded in a map file of :func:`save_map`, or None.

    None if the file records no key or cannot be read; reads only that entry, not the arrays.
    """
    try:
        with np.load(path, allow_pickle=False) as z:
            return str(z["key"]) if "key" in z.files else None
    except Exception:  # noqa: BLE001 -- any unreadable file simply has no known key
        return None


#: Largest ratio of inflated to stored bytes of a compressed array in a map file (our files are
#: stored uncompressed; a boolean map compresses at most ~100:1 with deflate).
MAX_INFLATION = 1000


def _check_npz_headers(z, p) -> None:
    """Check every map array's ``.npy`` header (shape, dtype) and zip sizes before reading it:
    2-D, one shape for all, the dtypes of :attr:`FeasibilityMap.FIELDS`, not a zip bomb.
    """
    from rcdpr.mapping.store import npz_header

    shape = None
    for name, dtype in FeasibilityMap.FIELDS.items():
        try:
            info = z.zip.getinfo(name + ".npy")
            a_shape, a_dtype = npz_header(z, name)
        except Exception as exc:  # noqa: BLE001 -- any unreadable header is one message
            raise ProblemError("map", f"{p}: array {name} cannot be read ({exc})") from None
        if len(a_shape) != 2 or a_dtype != np.dtype(dtype):
            raise ProblemError(f"map.{name}", f"{p}: is {a_dtype} {a_shape}, expected "
                                              f"{np.dtype(dtype)} (n_configs, n_points)")
        if shape is not None and a_shape != shape:
            raise ProblemError(f"map.{name}", f"{p}: has shape {a_shape}, not {shape}")
        shape = a_shape
        if info.compress_type and info.file_size > MAX_INFLATION * max(info.compress_size, 1):
            raise ProblemError(f"map.{name}", f"{p}: {info.compress_size:,} stored bytes inflate "
                                              f"to {info.file_size:,}; refused")


def load_map(path):
    """Load a ``.npz`` map; returns ``(FeasibilityMap, ArrayConfigurationSet or None)``.

    Raises
    ------
    ProblemError
        Field ``map`` when the file is missing, unreadable or lacks an array.
    """
    p = Path(path)
    if not p.is_file():
        raise ProblemError("map", f"no such file: {p}")
    try:
        z = np.load(p, allow_pickle=False)
    except Exception as exc:
        raise ProblemError("map", f"cannot read {p} as .npz: {exc}") from None
    with z:
        missing = [k for k in FeasibilityMap.FIELDS if k not in z.files]
        if missing:
            raise ProblemError("map", f"{p} lacks the arrays {missing}")
        _check_npz_headers(z, p)
        try:
            key = str(z["key"]) if "key" in z.files else None
            fm = FeasibilityMap(**{k: z[k] for k in FeasibilityMap.FIELDS}, key=key,
                                meta={"source": str(p)})
        except ValueError as exc:
            raise ProblemError("map", str(exc)) from None
        cs = None
        if "exit_points" in z.files:
            names = tuple(z["parameter_names"].tolist()) if "parameter_names" in z.files else ()
            par = z["parameter_array"] if "parameter_array" in z.files else None
            cs = ArrayConfigurationSet(z["exit_points"], names, par)
            if cs.n_configs != fm.n_configs:
                raise ProblemError("map.exit_points", f"{cs.n_configs} configurations, the map "
                                   f"has {fm.n_configs}")
    return fm, cs
