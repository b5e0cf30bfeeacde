"""The published numbers of the paper's case study (Gagliardini et al. 2016, §4), in one place.

Every consumer (the calibration score :mod:`casestudy.score`, the results page
:mod:`casestudy.page`, ``bench/pose_error_check.py``) reads them from here. Units as printed:
μ3 in mm in Table 2, in µm in Table 3; forces in N; times in s.
"""

from __future__ import annotations

from rcdpr.planning.costs import COST_NAMES

__all__ = ["COUNTS", "MACHINE", "N_RECONFIGURATIONS", "TABLE1", "TABLE2", "TABLE3",
           "TABLE3_CONFIGS", "TIME_S"]

#: The selection and graph counts of §4.2.1-4.2.2 (outer case) and §4.3 (inner case).
COUNTS = {"n_configs": 14400, "n_points_outer": 450, "n_points_inner": 500, "h1": 20,
          "h2": 0.25, "n_filtered": 1186, "n_dominant": 76, "n_m": 3, "n_covers": 784,
          "n_cover_configs": 57, "n_nodes": 452, "n_arcs": 10752, "inner_n_configs": 810,
          "inner_n_dominant": 14}

#: Table 1: (v1, v2, v3, v4) of C1*..C10* [m].
TABLE1 = ((-2.1, 0.1, -1.1, 3.4), (-1.85, 0.1, -1.1, 3.4), (-1.85, 0.35, -1.1, 3.4),
          (-1.85, 0.85, -1.1, 3.4), (-1.85, 2.4, 1.85, 3.4), (1.1, 0.1, 1.85, 2.65),
          (1.1, 0.1, 1.85, 3.4), (1.1, 0.1, 2.1, 3.4), (1.1, 0.6, 1.85, 3.4),
          (1.1, 0.85, 1.85, 3.4))

#: Table 2: optimized criterion -> its plan's (μ1, μ2 [N], μ3 [mm], μ4 [N], μ5 [N]).
TABLE2 = dict(zip(COST_NAMES, ((30, 234.8, 0.208, 578.1, 233.9), (34, 281.3, 0.217, 615.0, 232.8),
                               (56, 260.4, 0.132, 751.2, 504.5), (42, 238.9, 0.205, 542.3, 203.5),
                               (60, 135.0, 0.227, 561.8, 158.5))))

#: Reconfigurations of the optimal plans named in §4.2.3 (μ1: five, μ2: five, μ4: seven,
#: μ5: ten; the μ3 plan's are not named).
N_RECONFIGURATIONS = {"mu1": 5, "mu2": 5, "mu4": 7, "mu5": 10}

#: Table 3's two inner optima (w1, w2, w3) [m] by role: the suspended one (optimizes μ4, μ5 per
#: the text) and the fully constrained one (optimizes μ2, μ3 per the text).
TABLE3_CONFIGS = {"suspended": (0.75, 2.0, 1.25), "constrained": (0.75, 2.0, 0.25)}

#: Table 3: (w1, w2, w3) -> (μ2 [N], μ3 [µm], μ4 [N], μ5 [N]) of that one configuration.
TABLE3 = {TABLE3_CONFIGS["suspended"]: (526.31, 157.0, 841.99, 365.67),
          TABLE3_CONFIGS["constrained"]: (166.67, 331.0, 625.81, 205.69)}

#: Table 4: computation times [s] of Steps VI, VII, VIII and X, and the machine they ran on.
TIME_S = {"step_vi": 142335.0, "step_vii": 10.61, "step_viii": 492.64, "step_x": 0.018}
MACHINE = "Intel Core i7-3630QM @ 2.40 GHz, 8 GB RAM"
