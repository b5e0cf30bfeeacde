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

from rcdpr.planning.result import BUDGET_KINDS, Plan, make_steps

# The planners are imported on first use (PEP 562): they load scipy.optimize and networkx
# (~1 s), which a command that only reads the planning settings (every ``rcdpr`` command
# builds the ``rcdpr plan`` parser) must not pay.


def __getattr__(name):
    if name in ("exact_dp", "exact_dp_reference", "plan_exact"):
        from rcdpr.planning import exact as module
    elif name == "plan_paper":
        from rcdpr.planning import paper as module
    elif name == "plan":
        from rcdpr.planning import planner as module
    elif name in ("SwitchStructure", "transition_dense"):
        from rcdpr.planning import switch as module
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(module, name)

__all__ = ["Plan", "plan", "plan_paper", "plan_exact", "make_steps", "exact_dp", "exact_dp_reference",
           "SwitchStructure", "transition_dense", "BUDGET_KINDS"]
