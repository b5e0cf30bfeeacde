"""Shared pytest configuration.

Hypothesis runs derandomized with a fixed example budget so that CI is reproducible.
"""

import pytest
from hypothesis import HealthCheck, settings

from rcdpr import admission

settings.register_profile(
    "rcdpr", derandomize=True, deadline=None, max_examples=60,
    suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("rcdpr")


@pytest.fixture(autouse=True)
def _process_limits_reset():
    """Each test starts with the default memory budget and time limit: a node built in-process
    (its ``memory_budget`` / ``time_limit`` parameters) sets them for the whole process."""
    yield
    admission.set_memory_budget(None)
    admission.set_time_limit(None)
