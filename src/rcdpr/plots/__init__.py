"""Pictures (matplotlib, PNG): the problem (``render``), the path, the map, the plan and bag reports."""
