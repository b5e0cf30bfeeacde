"""The application layer, ROS-free: what the nodes and the CLI are thin adapters over.

* :mod:`rcdpr.app.execution`: :class:`~rcdpr.app.execution.ExecutionSession`, the step loop of
  a plan behind a small port (set-points, exit-point changes and their acks, clock, pause,
  cancel) that the executor node implements.
"""
