"""Loading problems: YAML text or mappings, files, and the bundled cases (``rcdpr/cases``)."""

from __future__ import annotations

import os
import pathlib
from typing import Any, Mapping, Union

from pydantic import ValidationError

from rcdpr.errors import ProblemError, UnknownCaseError
from rcdpr.model.fields import problem_error
from rcdpr.model.problem import Problem, _parse_yaml, _read_yaml

_CASES_DIR = pathlib.Path(__file__).resolve().parent.parent / "cases"
_PATH_SUFFIX = ".path.yaml"


def parse_problem(data: Union[Mapping[str, Any], str], *, base_dir: Union[str, os.PathLike, None] = None,
                  source: Union[str, os.PathLike, None] = None, data_dirs=None) -> Problem:
    """Validate a problem given as a mapping or as YAML text.

    Parameters
    ----------
    data : mapping or str
        The problem (YAML text is parsed with ``yaml.safe_load``).
    base_dir : path-like, optional
        Directory that relative mesh and path files are resolved against (default: the
        directory of ``source``, else the current directory).
    source : path-like, optional
        The file the data came from (reported by :attr:`Problem.source`).
    data_dirs : sequence of pathlib.Path, optional
        Resolved directories the path and mesh files must lie in (a request's problem): each
        is read by :func:`rcdpr.model.files.read_confined`, which checks the file it opened.

    Raises
    ------
    ProblemError
        With the dotted field name of the first error.
    """
    where = str(source) if source is not None else "problem"
    if isinstance(data, str):
        data = _parse_yaml(data, where)
    if not isinstance(data, Mapping):
        raise ProblemError(where, "the problem must be a YAML mapping with the keys name, robot, "
                                  "layout, task, environment, path")
    if base_dir is None and source is not None:
        base_dir = pathlib.Path(source).resolve().parent
    context = {"base_dir": str(base_dir) if base_dir is not None else None,
               "source": str(source) if source is not None else None,
               "data_dirs": list(data_dirs) if data_dirs is not None else None}
    try:
        return Problem.model_validate(dict(data), context=context)
    except ValidationError as exc:
        raise problem_error(exc) from None


def bundled_cases() -> list[str]:
    """Names of the bundled problems (``rcdpr/cases/*.yaml`` without the ``*.path.yaml``)."""
    names = [p.name[:-5] for p in _CASES_DIR.iterdir()
             if p.name.endswith(".yaml") and not p.name.endswith(_PATH_SUFFIX)]
    return sorted(names)


def bundled_case_path(name: str) -> pathlib.Path:
    """File of a bundled case (raises :class:`UnknownCaseError`)."""
    if name not in bundled_cases():
        raise UnknownCaseError("case", f"unknown case {name!r}; bundled cases: "
                                       f"{', '.join(bundled_cases())}")
    return _CASES_DIR / f"{name}.yaml"


def load_problem(case: Union[str, os.PathLike]) -> Problem:
    """Load a bundled case by name (``"tubular-outer"``) or a problem YAML file.

    Raises
    ------
    UnknownCaseError
        If ``case`` is neither a bundled name nor an existing file.
    ProblemError
        For a YAML syntax error or an invalid problem (dotted field name).
    """
    text = os.fspath(case)
    if not isinstance(case, os.PathLike) and text in bundled_cases():
        file = bundled_case_path(text)
    else:
        file = pathlib.Path(text).expanduser()
        if not file.is_file():
            raise UnknownCaseError("case", f"{text!r} is neither a bundled case nor an existing "
                                           f"file; bundled cases: {', '.join(bundled_cases())}")
    data = _read_yaml(file)
    return parse_problem(data if data is not None else {}, source=file)
