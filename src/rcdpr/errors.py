"""Typed failures of the core.

Every failure that a user can cause is an :class:`RcdprError`; the CLI prints it as one line
and exits 2, the ROS nodes map each subclass to an error code. Messages name the offending
field (dotted path, e.g. ``robot.anchors[3]``) and say what is wrong with it.
"""

from __future__ import annotations

import re

# numpy >= 2 reprs of scalars: np.float64(0.25), np.int64(3), np.str_('a'), np.True_
_NUMPY_REPR = re.compile(r"\bnp\.[a-z]+[0-9]*_?\(([^()]*)\)")
_NUMPY_BOOL = re.compile(r"\bnp\.(True|False)_")


#: ``{setting:NAME}`` or ``{setting:NAME=VALUE}`` in a message: a planning setting (a
#: :class:`rcdpr.planning.settings.PlanSettings` field), written in the terms of the interface
#: that shows the message (:func:`render_settings`)
_SETTING = re.compile(r"\{setting:(\w+)(?:=([^}]*))?\}")
#: how each interface names a setting: the field (Python API, ``PlanReconfiguration`` request
#: fields, which are the same names) or the ``rcdpr plan`` flag
SETTING_STYLES = ("field", "cli")


def setting(name: str, value=None) -> str:
    """The token of setting ``name`` (and a value to suggest) in a message.

    ``str(exc)`` shows ``h1`` / ``h1 = 10`` (the field: Python API and ROS request);
    ``exc.render("cli")`` shows ``--h1`` / ``--h1 10`` (the ``rcdpr plan`` flag), so that a hint
    names what the user can change where the message arrives.
    """
    return "{setting:%s}" % name if value is None else "{setting:%s=%s}" % (name, value)


def render_settings(text: str, style: str = "field") -> str:
    """``text`` with every :func:`setting` token written in ``style`` (``field`` or ``cli``)."""
    if style not in SETTING_STYLES:
        raise ValueError(f"style must be one of {SETTING_STYLES}, got {style!r}")

    def one(m):
        name, value = m.group(1), m.group(2)
        if style == "cli":
            flag = "--" + name.replace("_", "-")
            return flag if value is None else f"{flag} {value}"
        if value is None:
            return name
        return f"{name} = {value!r}" if not _is_number(value) else f"{name} = {value}"

    return _SETTING.sub(one, text)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def plain(text: str) -> str:
    """``text`` with every numpy scalar repr (``np.float64(0.25)``) as the plain value (``0.25``).

    Messages are built with ``{value!r}`` all over the core, and a value taken from an array
    is a numpy scalar; this keeps them readable wherever they were formatted.
    """
    return _NUMPY_BOOL.sub(r"\1", _NUMPY_REPR.sub(r"\1", text))


class RcdprError(Exception):
    """Base class of every failure of the core that is not a programming error.

    Its text never shows numpy reprs (:func:`plain`); planning settings in it are named as
    fields (``h1``), :meth:`render` names them in another interface's terms.
    """

    def __str__(self) -> str:
        return self.render("field")

    def render(self, style: str = "field") -> str:
        """The message with the settings named as ``style`` (:func:`render_settings`)."""
        return render_settings(plain(super().__str__()), style)


class ProblemError(RcdprError, ValueError):
    """Bad input: a problem file, a query, a parameter value.

    Parameters
    ----------
    field : str
        Dotted path of the offending field, e.g. ``layout.parameters.v1.values``.
    problem : str
        What is wrong with it, phrased so that the user knows what to change.
    """

    def __init__(self, field: str, problem: str):
        self.field = field
        self.problem = plain(problem)
        super().__init__(f"{field}: {problem}" if field else problem)


class UnknownCaseError(ProblemError):
    """A case name that is neither bundled nor an existing YAML file."""


class PathError(ProblemError):
    """Bad via points / segments / discretization of the task path (paper §3.4)."""


class MapStoreError(RcdprError):
    """A feasibility-map store that is missing, corrupted or belongs to another problem."""


class PlanningError(RcdprError):
    """No reconfiguration plan exists (e.g. a path point no configuration can reach)."""


class Cancelled(RcdprError):
    """A long computation was cancelled through its ``should_cancel`` callback."""


class DeadlineExceeded(Cancelled, TimeoutError):
    """A long computation ran past its deadline (:class:`rcdpr.deadline.Deadline`).

    Parameters
    ----------
    stage : str
        The computation, e.g. ``"Step VII selection"``.
    seconds : float
        Its deadline [s].
    knob : str
        What sets the deadline (a node parameter or flag), named in the message.
    """

    def __init__(self, stage: str, seconds: float, knob: str = ""):
        self.stage, self.seconds = stage, float(seconds)
        by = f" (set by {knob})" if knob else ""
        super().__init__(f"{stage}: not finished within its deadline of {self.seconds:g} s"
                         f"{by}; stopped")
