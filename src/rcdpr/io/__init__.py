"""Files on top of the core: plans and maps as files (``plan_io``)."""
