"""Robustness: Monte Carlo over what a real flight gets wrong, each trial the whole mission.

A trial perturbs the truth (cable length, load mass and drag, motion-capture noise and latency,
link delay, a gust); the lab measures what a lab measures (cable, masses, the window) with
errors of its instruments and keeps the nominal values of what it cannot measure (delays,
noise, drag). It then identifies the true world, plans on what it identified and believes, and
flies every tracker on the same plan (:func:`quadload_drake.mission.trial`). :func:`run_trial` is
a pure function of (world, seed) returning a small JSON-able record, so any
:class:`concurrent.futures.Executor` can run the trials (a process pool or Dask:
:mod:`quadload_drake.sweep.executors`; MPI's ``MPIPoolExecutor`` would do too) and a stopped
sweep can be resumed from the records it kept;
:func:`summarise` turns the records into pass rates, clearance quantiles and failure causes per
tracker.

See docs/sweeps.md#a-trial.
"""

import concurrent.futures
import contextlib
import dataclasses
import functools
import math
import re
import time
from collections import Counter

import numpy as np
from scipy.stats import binomtest, spearmanr

from quadload_drake.mission.trials import trial
from quadload_drake.mission.verdict import PASS_CLEARANCE_M
from quadload_drake.sweep.executors import trial_executor
from quadload_drake.world import (
    TRACKERS,
    Scenario,
    get_field,
    replace_field,
    validate,
    world_to_yaml,
)

__all__ = [
    "PERTURBATIONS",
    "MEASUREMENT_ERRORS",
    "perturbed_scenario",
    "run_trial",
    "trial_seeds",
    "cause_category",
    "wilson_interval",
    "DRAW_LABELS",
    "rank_correlations",
    "summarise",
    "missing_seeds",
    "sweep",
    "QUANTILES",
]

# What a flight gets wrong, as (dotted world field, how it is drawn). Relative draws scale the
# base value, absolute ones replace it. Delays are drawn continuous; the flight rounds them to
# its 5 ms tick (systems/motion_capture.py DELAY_TICK).
PERTURBATIONS = {
    "cable.length": ("relative", 0.95, 1.05),  # ±5 %
    "load.mass": ("relative", 0.70, 1.30),  # ±30 %
    "load.drag_coefficient": ("relative", 0.50, 1.50),  # ±50 %
    "motion_capture.noise_std": ("absolute", 0.0005, 0.002),  # m: 0.5–2 mm marker noise
    "motion_capture.latency_s": ("absolute", 0.0, 0.020),  # s: 0–2 mocap frames
    "command_link.delay_s": ("absolute", 0.0, 0.040),  # s: 0–2 command periods
    "gust.peak_speed": ("absolute", -1.0, 1.0),  # m/s along ±y, 1−cos profile
    "gust.duration": ("absolute", 0.5, 2.0),  # s
}
# What the lab measures, and how well (± m or kg, uniform): a tape-measured cable, weighed
# masses, the window's edges and position. Everything else the lab believes at its nominal value.
MEASUREMENT_ERRORS = {
    "cable.length": 0.01,
    "quadrotor.mass": 0.003,
    "load.mass": 0.003,
    "window.wall_y": 0.005,
    "window.gap_bottom": 0.005,
    "window.gap_top": 0.005,  # the upper edge: gap_bottom + gap_height
}
GUST_LATE_S = (
    1.0  # s: the gust starts in [mission.start, mission.start + t_F + this] (swing-up or pass)
)
QUANTILES = {"q05": 0.05, "q25": 0.25, "median": 0.5, "q75": 0.75, "q95": 0.95}


def _measured(base, truth, rng):
    """The lab's world: ``base`` with the measured fields of MEASUREMENT_ERRORS read off
    ``truth`` with an instrument error each; returns (world, errors)."""
    errors = {path: float(rng.uniform(-e, e)) for path, e in MEASUREMENT_ERRORS.items()}
    lab = base
    for path, error in errors.items():
        if path != "window.gap_top":  # (not a field: the upper edge, set through gap_height below)
            lab = replace_field(lab, path, get_field(truth, path) + error)
    w = truth.window
    top = w.gap_bottom + w.gap_height + errors["window.gap_top"]
    lab = replace_field(lab, "window.gap_height", top - lab.window.gap_bottom)
    return validate(lab), errors


def perturbed_scenario(world, rng, perturbations=None):
    """The truth as a real flight gets it wrong and the lab's measurement of it, drawn from the
    numpy Generator ``rng`` about the base ``world`` (``perturbations``: default PERTURBATIONS).

    Returns ``(scenario, draws)``: ``draws`` maps each perturbed dotted field (``PERTURBATIONS``
    and ``gust.start``) to the value it got (SI units), in draw order, and each measured field
    to the lab's error (keys ``lab.<field>``).
    """
    draws = {}
    for path, (kind, low, high) in (perturbations or PERTURBATIONS).items():
        u = float(rng.uniform(low, high))
        draws[path] = u * get_field(world, path) if kind == "relative" else u
    start = world.mission.start
    draws["gust.start"] = float(rng.uniform(start, start + world.mission.tf + GUST_LATE_S))
    truth = world
    for path, value in draws.items():
        truth = replace_field(truth, path, value)
    truth = validate(truth)
    lab, errors = _measured(world, truth, rng)
    draws.update({f"lab.{path}": e for path, e in errors.items()})
    return Scenario(truth, lab), draws


def run_trial(base_world, seed, trackers=TRACKERS, perturbations=None) -> dict:
    """One trial, a pure function of (``base_world``, ``seed``): perturb the truth, measure it
    as a lab would, identify, plan, fly.

    ``seed`` seeds both the perturbation (``np.random.default_rng(seed)``) and the mocap noise.
    The record is the JSON (``to_json``) of the trial's
    :class:`~quadload_drake.mission.TrialRecord`, or of its
    :class:`~quadload_drake.mission.FailedTrial` if the mission failed, with the ``draws``.
    """
    scenario, draws = perturbed_scenario(base_world, np.random.default_rng(seed), perturbations)
    record = trial(scenario, int(seed), trackers=trackers)
    return dataclasses.replace(record, draws=draws).to_json()


def trial_seeds(seed, trials):
    """Seeds of the trials of a sweep: trial i's is fixed by (``seed``, i) alone, so a longer
    sweep extends a shorter one and any trial can be rerun by itself with :func:`run_trial`."""
    return [int(child.generate_state(1)[0]) for child in np.random.SeedSequence(seed).spawn(trials)]


def cause_category(cause):
    """A failure cause without its numbers (time, centimetres), so that causes can be counted."""
    cause = re.sub(r" at t = .*$", "", cause)
    cause = re.sub(r"cleared by only .*$", f"cleared by < {PASS_CLEARANCE_M * 100:g} cm", cause)
    if cause.startswith("refused: "):  # the binding check, without its numbers and units
        check = re.sub(r"[-+]?\d+(\.\d+)?", "…", cause[len("refused: ") :])
        check = re.sub(r"… ?(cm|m/s²|m/s|m|N|rad|s)(?=[\s,;)]|$)", "…", check)
        return "refused: " + check
    return re.sub(r"^did not settle: (ran) .*$", r"did not settle: ran past the room", cause)


DELAY_BINS = ((0.0, 0.020), (0.020, 0.035), (0.035, 0.050), (0.050, math.inf))  # s


def total_delay(record):
    """The trial's true link delay plus capture latency (s)."""
    return record["draws"].get("command_link.delay_s", 0.0) + record["draws"].get(
        "motion_capture.latency_s", 0.0
    )


def wilson_interval(passed, n, confidence=0.95):
    """The Wilson score interval (95 %) of a pass rate of ``passed`` out of ``n`` (scipy's)."""
    interval = binomtest(int(passed), int(n)).proportion_ci(confidence, method="wilson")
    p = passed / n  # (it holds p; rounding alone could put an end a hair inside it, as at 6 of 6)
    return max(0.0, min(float(interval.low), p)), min(1.0, max(float(interval.high), p))


# Short names of the draws, for tables and figures.
DRAW_LABELS = {
    "cable.length": "L",
    "load.mass": "m_load",
    "load.drag_coefficient": "C_d",
    "motion_capture.noise_std": "noise",
    "motion_capture.latency_s": "latency",
    "command_link.delay_s": "link",
    "gust.peak_speed": "gust v",
    "gust.duration": "gust T",
    "gust.start": "gust t0",
}


def rank_correlations(records, tracker):
    """Spearman's rho of ``tracker``'s least clearance against each draw, over the flights that
    crossed (``{}`` below three crossings; a draw that did not vary is left out)."""
    crossed = [
        r
        for r in records
        if "error" not in r and r["trackers"][tracker]["least_clearance_m"] is not None
    ]
    if len(crossed) < 3:
        return {}
    least = [r["trackers"][tracker]["least_clearance_m"] for r in crossed]
    rho = {}
    for key in crossed[0]["draws"]:
        draws = [r["draws"][key] for r in crossed]
        if len(set(draws)) > 1 and len(set(least)) > 1:
            rho[key] = float(spearmanr(draws, least)[0])
    return rho


def summarise(records, trackers):
    """Per tracker: passes out of all trials (a trial that could not plan fails every tracker),
    the pass rate and its 95 % interval, refusals, aborts and flights that touched the wall,
    quantiles of the least clearance (m, over flights that reached the wall: neither refused nor
    aborted), the pass rate per total-delay bin (``DELAY_BINS``) and the failure causes counted."""
    summary = {}
    n = len(records)
    for name in trackers:
        flown = [r["trackers"][name] for r in records if "error" not in r]
        passed = sum(o["passed"] for o in flown)
        causes = Counter(cause_category(o["cause"]) for o in flown if not o["passed"])
        causes.update(f"mission error: {r['error'].split(':')[0]}" for r in records if "error" in r)
        crossed = [o for o in flown if o["least_clearance_m"] is not None]
        least = np.array([o["least_clearance_m"] for o in crossed])
        bins = []
        for low, high in DELAY_BINS:
            inside = [r for r in records if low <= total_delay(r) < high]
            ok = sum(1 for r in inside if "error" not in r and r["trackers"][name]["passed"])
            bins.append({"delay_s": [low, high], "trials": len(inside), "passed": ok})
        clearance = (
            {
                "crossings": int(least.size),
                "min": float(least.min()),
                **{k: float(np.quantile(least, q)) for k, q in QUANTILES.items()},
                "max": float(least.max()),
            }
            if least.size
            else {"crossings": 0}
        )
        low, high = wilson_interval(passed, n)
        summary[name] = {
            "trials": n,
            "passed": int(passed),
            "pass_rate": passed / n,
            "pass_rate_95ci": [low, high],
            "least_clearance_m": clearance,
            "refused": sum(1 for o in flown if o.get("refused")),
            "aborted": sum(1 for o in flown if o["aborted"]),
            "touched_wall": sum(1 for o in flown if o.get("contacts")),
            "by_total_delay": bins,
            "causes": dict(causes.most_common()),
        }
    return summary


def missing_seeds(seeds, done):
    """The seeds of ``seeds`` that no record of ``done`` answers, in order (a seed drawn twice
    is the same trial twice, so it needs two records). A record of another sweep is a ValueError."""
    left = Counter(r["seed"] for r in done)
    foreign = sorted((left - Counter(seeds)).elements())
    if foreign:
        raise ValueError(
            f"{len(foreign)} records (seeds {', '.join(map(str, foreign[:3]))}"
            f"{', ...' if len(foreign) > 3 else ''}) are not trials of this sweep"
        )
    todo = []
    for s in seeds:
        if left[s]:
            left[s] -= 1
        else:
            todo.append(s)
    return todo


def sweep(
    base_world,
    trials,
    *,
    seed=0,
    jobs=1,
    trackers=TRACKERS,
    executor=None,
    progress=None,
    perturbations=None,
    done=(),
):
    """Run ``trials`` trials of ``base_world`` and summarise them per tracker.

    Trials run on ``executor`` (a :class:`concurrent.futures.Executor`: a Dask client's, see
    :mod:`quadload_drake.sweep.executors`) or else on a pool of ``jobs`` fresh (spawned) processes.
    ``done`` holds records of this sweep already run (a resumed sweep): only the trials missing
    from it run. ``progress(i, record)`` is called as each new record arrives, in completion
    order (``i`` counts ``done`` too). Returns the summary (``trackers``), the ``records`` in
    trial order, the base world as YAML, the seeds' origin and this run's wall time (s).
    """
    if trials < 1 or jobs < 1:
        raise ValueError(f"trials and jobs must be at least 1, got {trials} and {jobs}")
    seeds = trial_seeds(seed, trials)
    todo = missing_seeds(seeds, done)
    one = functools.partial(
        run_trial, base_world, trackers=tuple(trackers), perturbations=perturbations
    )
    start = time.perf_counter()
    records = list(done)
    with contextlib.nullcontext(executor) if executor is not None else trial_executor(jobs) as pool:
        futures = [pool.submit(one, s) for s in todo]
        try:
            for future in concurrent.futures.as_completed(futures):
                records.append(future.result())
                if progress:
                    progress(len(records), records[-1])
        finally:
            for future in futures:
                future.cancel()
    order = {s: i for i, s in reversed(list(enumerate(seeds)))}
    records.sort(key=lambda r: order[r["seed"]])
    return {
        "trials": trials,
        "seed": seed,
        "jobs": jobs,
        "pass_clearance_m": PASS_CLEARANCE_M,
        "perturbations": {k: list(v) for k, v in (perturbations or PERTURBATIONS).items()},
        "wall_time_s": time.perf_counter() - start,
        "trackers": summarise(records, trackers),
        "records": records,
        "world": world_to_yaml(base_world),
    }
