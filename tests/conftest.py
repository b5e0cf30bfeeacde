"""Shared pytest configuration.

Hypothesis runs derandomized with a fixed example budget so that CI is reproducible.
"""

from hypothesis import HealthCheck, settings

settings.register_profile(
    "rcdpr", derandomize=True, deadline=None, max_examples=60,
    suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("rcdpr")
