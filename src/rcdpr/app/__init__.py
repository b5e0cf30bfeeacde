"""The application layer, ROS-free: what the nodes and the CLI are thin adapters over.

* :mod:`rcdpr.app.maps`: one store lookup per map request, :func:`~rcdpr.app.maps.obtain_map`
  (the CLI) and :class:`~rcdpr.app.maps.MapService` (the feasibility node: queue, turns, one
  computation per map, cancel);
* :mod:`rcdpr.app.planning`: :class:`~rcdpr.app.planning.PlanningService` (the planner node
  and ``rcdpr plan``: caches, one fetch per map, plans and their checks, the stored plans of
  :mod:`rcdpr.app.plan_cache`) and the plan check both fronts run;
* :mod:`rcdpr.app.requests`: a request in ROS terms (plain data) -> :class:`rcdpr.model.Problem`,
  meshes as arrays; bundled cases and files confined to data directories;
* :mod:`rcdpr.app.execution`: :class:`~rcdpr.app.execution.ExecutionSession`, the step loop of
  a plan behind a small port (set-points, exit-point changes and their acks, clock, pause,
  cancel) that the executor node implements.
"""
