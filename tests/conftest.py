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


@pytest.fixture
def inline_sweep(monkeypatch):
    """The sweep verb in this process, on cheap stand-in trials (``sweep_doubles``) run inline:
    patched where the verb and the runner look their executor up, whatever was imported first."""
    import contextlib

    import sweep_doubles

    from quadload_drake.commands import sweep as sweep_verb
    from quadload_drake.sweep import runner

    monkeypatch.setattr(sweep_doubles, "TRIAL_S", 0.0)
    monkeypatch.setattr(runner, "run_trial", sweep_doubles.cheap_trial)
    for module in (sweep_verb, runner):
        monkeypatch.setattr(
            module,
            "trial_executor",
            lambda jobs, dask=None: contextlib.nullcontext(sweep_doubles.InlineExecutor()),
        )
