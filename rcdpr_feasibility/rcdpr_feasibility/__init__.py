"""ROS 2 node computing feasibility maps of reconfigurable cable-driven parallel robots on request (ComputeFeasibilityMap action)."""
