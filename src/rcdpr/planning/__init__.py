"""Step X: the optimal reconfiguration plan (paper §3.10), and an exact planner beyond the paper.

Two planners share the objectives of :mod:`rcdpr.planning.costs`:

``paper``
    Steps VII-X as published: selection (:mod:`rcdpr.planning.selection`), the graph of Definitions 5-7
    over the configurations of the minimum covers (:mod:`rcdpr.planning.graph`), arc costs (eqs. 17-24)
    and the shortest path ``N0 -> Ne``. The graph is a DAG whose node order is topological, so
    the shortest path is a dynamic program over the nodes in that order — exact, linear in the
    arcs, and unlike Dijkstra it also handles the budget-augmented states.

``exact``
    A dynamic program over (path point, configuration) states using *every* filtered
    configuration, that may reconfigure at any point where both configurations are feasible
    (the condition of Corollary 2). No arc list is built: the transition
    ``min_{c'} V(c') + lam * sw(c', c)`` (``sw`` = exit-point changes, eq. 17) is computed
    exactly from per-cable exit-point groups (see :class:`SwitchStructure`). Budgets on the
    number of exit-point changes or of reconfigurations augment the state by the budget used.

Both return a :class:`Plan`. Every plan assigns one configuration to every path point, is
feasible at every point of the cleaned map, and switches only at points where both
configurations are feasible.
"""

from rcdpr.planning.exact import exact_dp, exact_dp_reference, plan_exact
from rcdpr.planning.paper import plan_paper
from rcdpr.planning.planner import plan
from rcdpr.planning.result import BUDGET_KINDS, Plan, make_steps
from rcdpr.planning.switch import SwitchStructure, transition_dense

__all__ = ["Plan", "plan", "plan_paper", "plan_exact", "make_steps", "exact_dp", "exact_dp_reference",
           "SwitchStructure", "transition_dense", "BUDGET_KINDS"]
