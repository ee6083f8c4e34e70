"""Stand-ins for the sweep's tests: an executor in this process, and a cheap trial that spawned
workers can import (a module of its own, found through sys.path)."""

import concurrent.futures
import time

import numpy as np

from quadload_drake.sweep.runner import perturbed_scenario

TRIAL_S = 0.4  # s: long enough that a kill lands while trials are in flight


class InlineExecutor(concurrent.futures.Executor):
    """Runs each trial when it is submitted, in this process."""

    def submit(self, fn, /, *args, **kwargs):
        future = concurrent.futures.Future()
        future.set_result(fn(*args, **kwargs))
        return future


def cheap_trial(base_world, seed, trackers, perturbations):
    """A record shaped as run_trial's, a pure function of the seed: the true draws, and a least
    clearance of 10 cm less 2 cm per 10 ms of link delay (so it follows the link delay)."""
    time.sleep(TRIAL_S)
    draws = perturbed_scenario(base_world, np.random.default_rng(seed), perturbations)[1]
    least = 0.10 - 2.0 * draws["command_link.delay_s"]
    passed = least >= 0.02
    flight = {
        "passed": passed,
        "refused": False,
        "aborted": False,
        "contacts": 0,
        "cause": None if passed else f"load cleared by only {least * 100:.1f} cm",
        "min_clearance_m": {"quad": 0.3, "cable": 0.2, "load": least},
        "least_clearance_m": least,
        "y_e_at_tf": 0.6,
    }
    return {"seed": int(seed), "draws": draws, "trackers": {t: dict(flight) for t in trackers}}
