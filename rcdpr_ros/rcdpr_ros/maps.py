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

"""Feasibility maps as messages, and the map settings both nodes derive from ``metrics``.

* :func:`map_settings` turns the ``metrics`` parameter, which both nodes declare with the same
  :data:`METRICS_DESCRIPTION`, into the map settings (part of the map key);
* :func:`map_to_data_msg` / :func:`map_from_data_msg` carry the map arrays for a planner on
  another machine.
"""

import array

import numpy as np
from rcdpr.errors import MapStoreError, ProblemError
from rcdpr.mapping.fmap import FeasibilityMap
from rcdpr.mapping.key import MapSettings
from rcdpr_msgs.msg import FeasibilityMapData

#: Description of the ``metrics`` parameter of the feasibility and the planner node.
METRICS_DESCRIPTION = ('where tensions / pose errors are evaluated: all, culled, or empty '
                       '= the core default (rcdpr.mapping.engine.MapSettings); planner and '
                       'feasibility node must agree (it is part of the map key)')


def map_settings(metrics):
    """Map settings of the ``metrics`` parameter (empty: the core's default).

    Both nodes build their settings here, so that equal parameters give equal map keys.
    A bad value raises ``ProblemError`` naming the parameter ``metrics``.
    """
    if not metrics:
        return MapSettings()
    try:
        return MapSettings(metrics=metrics)
    except ProblemError as exc:
        raise ProblemError('metrics', exc.problem) from None



def _wire_dtype(dtype):
    """The dtype of a map field in ``FeasibilityMapData`` (booleans travel as uint8)."""
    return np.dtype(np.uint8) if dtype == np.bool_ else np.dtype(dtype)


def map_to_data_msg(fmap):
    """``FeasibilityMapData`` carrying the arrays of ``fmap`` (C order, exact float64).

    The fields are those of ``FeasibilityMap.FIELDS`` (the message has one array each).
    """
    msg = FeasibilityMapData(map_id=str(fmap.key or ''), n_configs=int(fmap.n_configs),
                             n_points=int(fmap.n_points))
    for name, dtype in FeasibilityMap.FIELDS.items():
        w = _wire_dtype(dtype)
        setattr(msg, name, array.array(w.char, np.ascontiguousarray(getattr(fmap, name),
                                                                    dtype=w).tobytes()))
    return msg


def map_from_data_msg(msg):
    """The :class:`rcdpr.mapping.fmap.FeasibilityMap` of a ``FeasibilityMapData``.

    None when the message carries no arrays; :class:`rcdpr.errors.MapStoreError` when an
    array does not have ``n_configs * n_points`` values.
    """
    n = msg.n_configs * msg.n_points
    if n == 0 or len(msg.feasible) == 0:
        return None
    shape = (msg.n_configs, msg.n_points)
    arrays = {}
    for name, dtype in FeasibilityMap.FIELDS.items():
        a = np.frombuffer(memoryview(getattr(msg, name)).cast('B'), dtype=_wire_dtype(dtype))
        if a.size != n:
            raise MapStoreError(f'map data {name} has {a.size} values, expected {n}')
        arrays[name] = a.reshape(shape).astype(dtype)
    return FeasibilityMap(**arrays, key=msg.map_id, meta={'transferred': True})
