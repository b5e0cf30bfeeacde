"""ROS 2 planner node (PlanReconfiguration service) and executor node (ExecutePlan action) of rcdpr."""
