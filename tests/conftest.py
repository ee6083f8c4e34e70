"""Shared test settings: hypothesis is derandomized so CI never flakes; one simulated flight."""

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile(
    "ci",
    derandomize=True,
    deadline=None,
    max_examples=25,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile("ci")


@pytest.fixture(scope="session")
def hummingbird_flight():
    """The default world's simulated identification flight, flown once for the modules reading
    it."""
    from quadload_drake.flights.identification_flight import fly_identification
    from quadload_drake.world import load_scenario

    return fly_identification(load_scenario("hummingbird"))
