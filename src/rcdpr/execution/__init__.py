"""Executing a plan: cable states along the path (``trajectory``) and ros2 bags of executed tasks (``bag``)."""
