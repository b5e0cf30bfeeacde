# Copyright 2026 rcdpr developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""Declare a node parameter with its full descriptor in one call (both rcdpr node packages).

Every rcdpr parameter is declared with a description that states its unit, its type (taken
from the default), a range for numbers and, unless it may change at run time, ``read_only``::

    declare(node, 'map_timeout', 600.0, 'default max wait for a feasibility map [s]',
            range=(0.1, 86400.0), read_only=False)

rclpy then enforces the type, the range and ``read_only`` on every set.
"""

from rcdpr import admission
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import ParameterType

_TYPES = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
          float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING}


def descriptor(default, description, *, range=None, read_only=True, constraints=''):
    """The ``ParameterDescriptor`` of a parameter with this default.

    Parameters
    ----------
    default : bool, int, float, str or list of str
        Its type is the parameter's type.
    description : str
        What it is, with its unit in brackets (``[s]``, ``[-]``).
    range : (lo, hi), optional
        Inclusive bounds of a number (``IntegerRange`` with step 1, or ``FloatingPointRange``).
    read_only : bool
    constraints : str
        ``additional_constraints`` in plain words.
    """
    if isinstance(default, list):
        kind = ParameterType.PARAMETER_STRING_ARRAY
    else:
        kind = _TYPES[type(default)]
    d = ParameterDescriptor(type=kind, description=description, read_only=read_only,
                            additional_constraints=constraints)
    if range is not None:
        lo, hi = range
        if kind == ParameterType.PARAMETER_INTEGER:
            d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
        elif kind == ParameterType.PARAMETER_DOUBLE:
            d.floating_point_range = [FloatingPointRange(from_value=float(lo),
                                                         to_value=float(hi))]
        else:
            raise ValueError(f'range given for a {type(default).__name__} parameter')
    return d


def declare(node, name, default, description, **kwargs):
    """Declare ``name`` on ``node`` (see :func:`descriptor`) and return its value."""
    node.declare_parameter(name, default, descriptor(default, description, **kwargs))
    return node.get_parameter(name).value


def declare_memory_budget(node, what):
    """Declare ``memory_budget`` (``what`` may allocate [bytes]), hand it to
    :func:`rcdpr.admission.set_memory_budget` and log the budget in force; both nodes use it.
    """
    budget = declare(node, 'memory_budget', 0, f'memory {what} may allocate [bytes]; estimates '
                     'above it are refused before allocating (0 = $RCDPR_MEMORY_BUDGET or half '
                     'the physical memory)', range=(0, 2 ** 62))
    admission.set_memory_budget(budget or None)
    node.get_logger().info(f'memory budget {admission.human_bytes(admission.memory_budget())}')
    return budget


def declare_time_limit(node):
    """Declare ``time_limit`` (the longest estimated map time admitted [s]), hand it to
    :func:`rcdpr.admission.set_time_limit` and return it.
    """
    limit = declare(node, 'time_limit', admission.DEFAULT_TIME_LIMIT, 'longest estimated '
                    'time of one map computation admitted [s] (poses x the per-pose time '
                    'measured on a sample before the map starts); a map estimated longer is '
                    'refused with the estimate and this limit (0 = no limit)',
                    range=(0.0, 31536000.0))
    admission.set_time_limit(limit)
    return limit
