"""Score of a reconstruction of the case study against the paper's published facts (§4).

A pure function of computed quantities: :func:`score` takes a mapping ``name -> value`` of what
was measured on a candidate's feasibility maps (``bench/calibrate_reconstruction.py`` measures
them) and returns one residual per fact of :data:`FACTS` and the totals. Which facts are
*fitted* (they rank the candidates) and which are held back as *validation* (reported, never
used to choose) is fixed here, before any search (docs/reconstruction.md, issue 12):

* fitted: the inner case (n_d = 14, each dominant configuration covers P_in alone, the paper's
  procedure finds a plan) and the outer selection counts of §4.2.1-4.2.2 (n_C', n_d, n_m, the
  covering triplets and their configurations, the graph's nodes and arcs, Table 1's
  configurations dominant, the two shared maps, the paper's procedure finds a plan);
* validation: Table 2 (the five optimal plans' costs, the μ1 plan's reconfigurations and start
  configuration), Table 3 (the inner optima and their costs).

The covering combinations and their configurations are counted per configuration, as the
paper's 784 / 57 are (``Selection.summary``: ``n_covers``, ``n_cover_configs``); calibration
rounds 1-5 counted them per class of identical maps (``n_covers_per_class``,
``n_cover_classes``), which made one class cover 1 against 784.

Residuals (all >= 0, 0 = agrees with the paper):

* ``count``: |ln((ours + 1) / (paper + 1))| (a factor e off costs 1, whatever the magnitude);
* ``fraction``: |ours - paper| for values in [0, 1];
* ``flag``: 0 if ours equals the paper's (a boolean or an exact small integer), else 1;
* ``cost``: |ln(ours / paper)| for positive costs.

A fact whose value was not measured (e.g. the outer case of an inner-only candidate) has the
residual None and does not enter the totals; ``n_missing`` counts them. A failed gate (the
paper's procedure finds no plan) weighs :data:`GATE_WEIGHT`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from casestudy import paper
from rcdpr.planning.costs import COST_NAMES

__all__ = ["FACTS", "GATE_WEIGHT", "TABLE1", "TABLE3", "Fact", "Score", "residual", "score"]

#: Weight of a failed gate (the paper's procedure must find a plan).
GATE_WEIGHT = 10.0

#: Table 1 (v1, v2, v3, v4) of C1*..C10* [m], and Table 3's two inner optima (w1, w2, w3) [m]
#: by role (:mod:`casestudy.paper`).
TABLE1 = paper.TABLE1
TABLE3 = paper.TABLE3_CONFIGS


@dataclass(frozen=True)
class Fact:
    """One published fact: its name, the paper's value, the residual kind, fitted or validation,
    its weight in the total and a description.
    """

    name: str
    paper: Any
    kind: str            # count | fraction | flag | cost | gate
    role: str            # fit | validation
    weight: float = 1.0
    text: str = ""


FACTS: tuple = (
    # ---- fitted: inner case (§4.3)
    Fact("inner.paper_plan", True, "gate", "fit", GATE_WEIGHT,
         "inner: `--planner paper --h1 20 --h2 0.25` finds a plan"),
    Fact("inner.n_dominant", paper.COUNTS["inner_n_dominant"], "count", "fit", 1.0, "inner n_d"),
    Fact("inner.alone_fraction", 1.0, "fraction", "fit", 2.0,
         "inner: fraction of the dominant configurations covering P_in alone"),
    Fact("inner.n_alone", paper.COUNTS["inner_n_dominant"], "count", "fit", 1.0,
         "inner: configurations covering P_in alone (among the dominant)"),
    # ---- fitted: outer selection and graph (§4.2.1-4.2.2, Table 1, §4.2.3)
    Fact("outer.paper_plan", True, "gate", "fit", GATE_WEIGHT,
         "outer: `--planner paper --h1 20 --h2 0.25` finds a plan"),
    Fact("outer.mu1_plan.within_8", True, "gate", "fit", GATE_WEIGHT / 2,
         "outer: the μ1 plan needs at most 8 reconfigurations (acceptance criterion of issue 12; "
         "the paper's exact count, 5, is validation)"),
    Fact("outer.n_filtered", paper.COUNTS["n_filtered"], "count", "fit", 1.0, "outer n_C'"),
    Fact("outer.n_dominant", paper.COUNTS["n_dominant"], "count", "fit", 1.0, "outer n_d"),
    Fact("outer.n_m", paper.COUNTS["n_m"], "flag", "fit", 2.0, "outer n_m"),
    Fact("outer.n_covers", paper.COUNTS["n_covers"], "count", "fit", 0.5,
         "outer: covering combinations of n_m, per configuration (the paper's count)"),
    Fact("outer.n_cover_configs", paper.COUNTS["n_cover_configs"], "count", "fit", 0.5,
         "outer: dominant configurations in a covering combination, per configuration"),
    Fact("outer.n_nodes", paper.COUNTS["n_nodes"], "count", "fit", 0.5, "outer graph nodes"),
    Fact("outer.n_arcs", paper.COUNTS["n_arcs"], "count", "fit", 0.5, "outer graph arcs"),
    Fact("outer.table1_dominant", len(TABLE1), "count", "fit", 1.0,
         "outer: Table 1 configurations C1*-C10* among the dominant ones (counting class members)"),
    Fact("outer.shared_c1_c4", True, "flag", "fit", 0.5, "outer: C1*-C4* share one cleaned map"),
    Fact("outer.shared_c6_c10", True, "flag", "fit", 0.5, "outer: C6*-C10* share one cleaned map"),
    # ---- validation: Table 2 and the μ1 plan (§4.2.3)
    Fact("outer.mu1_plan.n_reconfigurations", paper.N_RECONFIGURATIONS["mu1"], "count",
         "validation", 1.0, "outer μ1-optimal plan: reconfigurations"),
    Fact("outer.mu1_plan.starts_c10", True, "flag", "validation", 1.0,
         "outer μ1-optimal plan starts in C10* (or a configuration with C10*'s map)"),
    *(Fact(f"outer.table2.{opt}.{mu}", paper.TABLE2[opt][k], "cost", "validation", 0.2,
           f"Table 2: {mu} of the {opt}-optimal plan (paper planner)")
      for opt in COST_NAMES for k, mu in enumerate(COST_NAMES)),
    # ---- validation: Table 3 (§4.3)
    Fact("inner.table3.suspended_alone", True, "flag", "validation", 1.0,
         "inner: (0.75, 2, 1.25) covers P_in alone"),
    Fact("inner.table3.constrained_alone", True, "flag", "validation", 1.0,
         "inner: (0.75, 2, 0.25) covers P_in alone"),
    *(Fact(f"inner.table3.{w}.{mu}", paper.TABLE3[TABLE3[w]][k], "cost", "validation", 0.25,
           f"Table 3: {mu} of {TABLE3[w]}")
      for w in ("suspended", "constrained") for k, mu in enumerate(("mu2", "mu3", "mu4", "mu5"))),
)


def residual(kind: str, paper, ours) -> float | None:
    """Residual of one fact (see the module docstring); None when ``ours`` is None."""
    if ours is None:
        return None
    if kind == "count":
        return abs(math.log((float(ours) + 1.0) / (float(paper) + 1.0)))
    if kind == "fraction":
        return abs(float(ours) - float(paper))
    if kind in ("flag", "gate"):
        return 0.0 if ours == paper else 1.0
    if kind == "cost":
        if not (isinstance(ours, (int, float)) and math.isfinite(ours) and ours > 0):
            return 1.0 + abs(math.log(1e-3))      # unusable cost: as bad as a factor 1000 off
        return abs(math.log(float(ours) / float(paper)))
    raise ValueError(f"unknown kind {kind!r}")


@dataclass
class Score:
    """Residual of every fact (``rows``: (Fact, ours, residual or None)) and the weighted totals
    of the fitted and the validation facts that were measured.
    """

    rows: list            # (Fact, ours, residual)
    fit: float            # weighted sum of the fitted residuals that were measured
    validation: float     # weighted sum of the validation residuals that were measured
    n_missing: int        # facts not measured
    gates_passed: bool    # every measured gate passed

    def as_dict(self) -> dict:
        return {"fit": self.fit, "validation": self.validation, "n_missing": self.n_missing,
                "gates_passed": self.gates_passed,
                "rows": {f.name: {"ours": o, "residual": r} for f, o, r in self.rows}}


def score(measured: Mapping[str, Any]) -> Score:
    """Residuals of ``measured`` (``fact name -> value``) against :data:`FACTS`.

    Unknown names in ``measured`` are an error (a typo would silently drop a fact).
    """
    known = {f.name for f in FACTS}
    extra = sorted(set(measured) - known)
    if extra:
        raise KeyError(f"unknown facts {extra}; known: {sorted(known)}")
    rows, fit, val, missing, gates = [], 0.0, 0.0, 0, True
    for f in FACTS:
        ours = measured.get(f.name)
        r = residual(f.kind, f.paper, ours)
        rows.append((f, ours, r))
        if r is None:
            missing += 1
            continue
        if f.kind == "gate" and r > 0:
            gates = False
        if f.role == "fit":
            fit += f.weight * r
        else:
            val += f.weight * r
    return Score(rows=rows, fit=fit, validation=val, n_missing=missing, gates_passed=gates)
