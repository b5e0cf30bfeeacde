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

"""Messages <-> core types of the feasibility node (the only module of it that knows both).

* :func:`summary_to_msg` summarizes a :class:`rcdpr.mapping.fmap.FeasibilityMap` (paper §3.6);
* :func:`error_code_of` maps core exceptions to the error codes of the action (the one table
  of this package); the ``error_msg`` is :func:`rcdpr_ros.errors.error_message_of`.

Problems, durations and map arrays are converted by :mod:`rcdpr_ros.problems` and
:mod:`rcdpr_ros.maps`, shared with the planner package.
"""

import numpy as np
from rcdpr.app.maps import MapBusy, MapListener
from rcdpr.constraints.evaluate import CONSTRAINT_BITS
from rcdpr.errors import Cancelled, MapStoreError, ProblemError, UnknownCaseError
from rcdpr.app.requests import FileNotAllowedError
from rcdpr.mapping.engine import STAGE
from rcdpr_msgs.action import ComputeFeasibilityMap
from rcdpr_msgs.msg import FeasibilityMapSummary
from rcdpr_ros import errors
from rcdpr_ros.problems import duration_to_msg


def summary_to_msg(fmap, seconds=0.0):
    """``FeasibilityMapSummary`` of a map (counts over all n_C * n_P poses, §3.6)."""
    failed = np.asarray(fmap.failed)
    feasible = np.asarray(fmap.feasible, dtype=bool)
    meta = fmap.meta or {}

    def count(name):
        return int(np.count_nonzero(failed & CONSTRAINT_BITS[name])) if name in CONSTRAINT_BITS \
            else 0

    return FeasibilityMapSummary(
        map_id=str(fmap.key or ''), case_name=str(meta.get('case') or ''),
        n_configs=int(fmap.n_configs), n_points=int(fmap.n_points),
        feasible_fraction=float(feasible.mean()) if feasible.size else 0.0,
        n_wrench_infeasible=count('wrench_feasibility'),
        n_cable_interference=count('cable_interference'),
        n_environment_collision=count('environment_collision'),
        n_pose_error=count('pose_error'),
        n_configs_covering_all=int(np.count_nonzero(feasible.all(axis=1))),
        n_points_uncovered=int(np.count_nonzero(~feasible.any(axis=0))),
        from_cache=bool(meta.get('cache_hit', False)), compute_time=duration_to_msg(seconds))


class GoalFeedback(MapListener):
    """The state of a goal's map computation as its feedback."""

    def __init__(self, goal_handle):
        self.publish = goal_handle.publish_feedback

    def queued(self, position):
        self.publish(_F(state=_F.STATE_QUEUED, queue_position=position))

    def computing(self):
        self.publish(_F(state=_F.STATE_COMPUTING))

    def progress(self, update):
        if update.stage == STAGE:                # the map itself, not its exit-point tables
            self.publish(_F(state=_F.STATE_COMPUTING, fraction_done=update.fraction,
                            eta=duration_to_msg(update.eta)))

    def storing(self):
        self.publish(_F(state=_F.STATE_STORING, fraction_done=1.0))


# ----------------------------------------------------------------------------- errors
_R, _F = ComputeFeasibilityMap.Result, ComputeFeasibilityMap.Feedback


#: exception -> error code of the action result, first match wins
_CODES = ((FileNotAllowedError, _R.FILE_NOT_ALLOWED), (UnknownCaseError, _R.UNKNOWN_CASE),
          (ProblemError, _R.INVALID_PROBLEM), (Cancelled, _R.CANCELLED),
          (MapStoreError, _R.COMPUTE_FAILED), (MapBusy, _R.BUSY))


def error_code_of(exc, default=_R.UNKNOWN):
    """Error code of the ComputeFeasibilityMap result for an exception.

    ``default`` when the table has none: ``UNKNOWN``, or ``COMPUTE_FAILED`` for a failure
    inside the map engine.
    """
    return errors.error_code_of(exc, _CODES, default)
