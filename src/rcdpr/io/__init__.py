"""Files and requests on top of the core: plans and maps as files (``plan_io``), ROS-free translation
of planning requests into problems (``problem_request``).
"""
