"""The Monte Carlo sweep: perturbations in their stated ranges, a trial a pure function of
(world, seed), pass rates counted from the records, and the verb's one-line errors."""

import dataclasses
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sweep_doubles import InlineExecutor

from quadload_drake import cli
from quadload_drake.sweep import runner as sweep_module
from quadload_drake.sweep.runner import (
    MEASUREMENT_ERRORS,
    PERTURBATIONS,
    missing_seeds,
    perturbed_scenario,
    run_trial,
    summarise,
    sweep,
    trial_seeds,
    wilson_interval,
)
from quadload_drake.world import World

BASE = World()
UNPERTURBED = (
    "quadrotor",
    "attitude_loop",
    "hover",
    "chirp",
    "gains",
    "window",
    "mission",
    "simulation",
)


@settings(max_examples=10)
@given(seed=st.integers(0, 2**32 - 1))
def test_perturbed_scenario_is_deterministic_for_a_seed(seed):
    first = perturbed_scenario(BASE, np.random.default_rng(seed))
    again = perturbed_scenario(BASE, np.random.default_rng(seed))
    assert first == again


@settings(max_examples=10)
@given(seed=st.integers(0, 2**32 - 1))
def test_perturbed_scenario_stays_within_the_stated_ranges(seed):
    scenario, draws = perturbed_scenario(BASE, np.random.default_rng(seed))
    world = scenario.truth
    assert 0.95 * BASE.cable.length <= world.cable.length <= 1.05 * BASE.cable.length
    assert 0.7 * BASE.load.mass <= world.load.mass <= 1.3 * BASE.load.mass
    assert (
        0.5 * BASE.load.drag_coefficient
        <= world.load.drag_coefficient
        <= 1.5 * BASE.load.drag_coefficient
    )
    assert 0.0005 <= world.motion_capture.noise_std <= 0.002
    assert 0.0 <= world.motion_capture.latency_s <= 0.020
    assert 0.0 <= world.command_link.delay_s <= 0.040
    assert abs(world.gust.peak_speed) <= 1.0
    assert 0.5 <= world.gust.duration <= 2.0
    m = BASE.mission
    assert m.start <= world.gust.start <= m.start + m.tf + 1.0
    assert set(draws) == (
        set(PERTURBATIONS) | {"gust.start"} | {f"lab.{path}" for path in MEASUREMENT_ERRORS}
    )
    assert draws["cable.length"] == world.cable.length and draws["gust.start"] == world.gust.start
    for name in UNPERTURBED:
        assert getattr(world, name) == getattr(BASE, name), name
    assert BASE == World()  # the base world is not touched


@settings(max_examples=10)
@given(seed=st.integers(0, 2**32 - 1))
def test_the_lab_measures_what_a_lab_can_and_believes_the_rest_nominal(seed):
    """Cable, masses and window read off the truth within the instruments' errors; delays,
    noise, drag and gust unknown to the lab, so believed at the base world's values."""
    scenario = perturbed_scenario(BASE, np.random.default_rng(seed))[0]
    truth, lab = scenario.truth, scenario.lab
    assert abs(lab.cable.length - truth.cable.length) <= 0.01
    assert abs(lab.load.mass - truth.load.mass) <= 0.003
    assert abs(lab.quadrotor.mass - truth.quadrotor.mass) <= 0.003
    for edge in (lambda w: w.wall_y, lambda w: w.gap_bottom, lambda w: w.gap_bottom + w.gap_height):
        assert abs(edge(lab.window) - edge(truth.window)) <= 0.005 + 1e-12
    assert lab.command_link == BASE.command_link and lab.motion_capture == BASE.motion_capture
    assert lab.load.drag_coefficient == BASE.load.drag_coefficient and lab.gust == BASE.gust
    assert truth.command_link != BASE.command_link  # the truth was perturbed, the lab not told


def test_trial_seeds_extend_and_differ():
    assert trial_seeds(7, 40) == trial_seeds(7, 100)[:40]
    assert len(set(trial_seeds(7, 100))) == 100
    assert trial_seeds(7, 5) != trial_seeds(8, 5)


def flown(passed, clearance, cause=None, aborted=False):
    """A record's flight; an aborted one (that touched nothing) has no clearance, as the real."""
    least = None if aborted else clearance
    return {
        "passed": passed,
        "cause": cause,
        "aborted": aborted,
        "y_e_at_tf": 0.6,
        "min_clearance_m": None if aborted else {"quad": clearance, "cable": 0.5, "load": 0.5},
        "least_clearance_m": least,
    }


def delays(link, latency):
    return {"command_link.delay_s": link, "motion_capture.latency_s": latency}


REFUSED = {
    "passed": False,
    "refused": True,
    "aborted": False,
    "contacts": 0,
    "y_e_at_tf": None,
    "cause": "refused: predicted least clearance 1.2 cm (load) is under the 2 cm pass margin",
    "min_clearance_m": None,
    "least_clearance_m": None,
}
RECORDS = [
    {
        "seed": 1,
        "draws": delays(0.01, 0.0),
        "trackers": {"paper": flown(True, 0.05), "tvlqr": flown(True, 0.03)},
    },
    {
        "seed": 2,
        "draws": delays(0.02, 0.01),
        "trackers": {
            "paper": {
                **flown(False, -0.01, "quad hit the upper edge at t = 8.21 s"),
                "contacts": 1,
            },
            "tvlqr": flown(True, 0.04),
        },
    },
    {
        "seed": 3,
        "draws": delays(0.03, 0.01),
        "trackers": {
            "paper": flown(False, 0.01, "load cleared by only 1.0 cm"),
            "tvlqr": flown(False, 0.4, "aborted before the wall", aborted=True),
        },
    },
    {"seed": 4, "draws": delays(0.04, 0.02), "error": "RuntimeError: the QP is infeasible"},
    {"seed": 5, "draws": delays(0.0, 0.0), "trackers": {"paper": REFUSED, "tvlqr": REFUSED}},
]


def test_summary_counts_passes_over_all_trials_and_names_the_causes():
    s = summarise(RECORDS, ("paper", "tvlqr"))
    assert (s["paper"]["passed"], s["paper"]["trials"], s["paper"]["pass_rate"]) == (1, 5, 0.2)
    assert (s["tvlqr"]["passed"], s["tvlqr"]["pass_rate"]) == (2, 0.4)
    refused = "refused: predicted least clearance … (load) is under the … pass margin"
    assert s["paper"]["causes"] == {
        "quad hit the upper edge": 1,
        "load cleared by < 2 cm": 1,
        "mission error: RuntimeError": 1,
        refused: 1,
    }
    assert s["tvlqr"]["causes"] == {
        "aborted before the wall": 1,
        "mission error: RuntimeError": 1,
        refused: 1,
    }
    assert (s["paper"]["refused"], s["paper"]["aborted"], s["paper"]["touched_wall"]) == (1, 0, 1)
    assert (s["tvlqr"]["refused"], s["tvlqr"]["aborted"], s["tvlqr"]["touched_wall"]) == (1, 1, 0)


def test_summary_bins_the_pass_rate_by_the_total_delay():
    """Link delay plus capture latency: 10, 30, 40, 60 and 0 ms in the records above."""
    bins = summarise(RECORDS, ("paper", "tvlqr"))["tvlqr"]["by_total_delay"]
    assert [(b["trials"], b["passed"]) for b in bins] == [(2, 1), (1, 1), (1, 0), (1, 0)]


def test_summary_clearance_distribution_is_over_the_crossings():
    s = summarise(RECORDS, ("paper", "tvlqr"))
    paper, tvlqr = s["paper"]["least_clearance_m"], s["tvlqr"]["least_clearance_m"]
    assert (paper["crossings"], paper["min"], paper["median"], paper["max"]) == (
        3,
        -0.01,
        0.01,
        0.05,
    )
    assert (tvlqr["crossings"], tvlqr["min"], tvlqr["max"]) == (
        2,
        0.03,
        0.04,
    )  # the abort is left out


def test_wilson_interval_brackets_the_rate():
    assert wilson_interval(0, 10)[0] == 0.0 and wilson_interval(10, 10)[1] == 1.0
    low, high = wilson_interval(95, 100)
    assert low < 0.95 < high
    np.testing.assert_allclose((low, high), (0.8882, 0.9785), atol=1e-4)  # Wilson (1927) by hand
    for n in range(1, 60):  # the rate itself is inside, to the last bit (6/6 rounded out once)
        for passed in range(n + 1):
            low, high = wilson_interval(passed, n)
            assert low <= passed / n <= high, (passed, n)


def test_sweep_runs_the_derived_seeds_on_the_given_executor(monkeypatch):
    calls = []

    def fake_trial(world, seed, trackers, perturbations):
        calls.append(seed)
        passed = seed % 2 == 0
        verdict = flown(passed, 0.05, None if passed else "did not come to hover beyond the wall")
        return {
            "seed": seed,
            "draws": delays(0.02, 0.01),
            "trackers": {t: verdict for t in trackers},
        }

    monkeypatch.setattr(sweep_module, "run_trial", fake_trial)
    progress = []
    result = sweep(
        BASE,
        6,
        seed=3,
        executor=InlineExecutor(),
        trackers=("paper",),
        progress=lambda i, r: progress.append(i),
    )
    assert calls == trial_seeds(3, 6) and progress == [1, 2, 3, 4, 5, 6]
    assert [r["seed"] for r in result["records"]] == calls  # in trial order
    assert result["trackers"] == summarise(result["records"], ("paper",))
    assert result["trackers"]["paper"]["passed"] == sum(s % 2 == 0 for s in calls)
    json.dumps(result)


def test_a_resumed_sweep_runs_only_the_missing_trials(monkeypatch):
    """Records already run are kept, not rerun; a seed drawn twice needs two records."""
    calls = []
    monkeypatch.setattr(
        sweep_module,
        "run_trial",
        lambda world, seed, **kw: (
            calls.append(seed)
            or {"seed": seed, "draws": delays(0.0, 0.0), "trackers": {"paper": flown(True, 0.05)}}
        ),
    )
    seeds = trial_seeds(3, 5)
    done = [{"seed": seeds[3], "draws": delays(0.0, 0.0), "trackers": {"paper": flown(True, 0.05)}}]
    result = sweep(BASE, 5, seed=3, executor=InlineExecutor(), trackers=("paper",), done=done)
    assert calls == seeds[:3] + seeds[4:]
    assert [r["seed"] for r in result["records"]] == seeds
    assert missing_seeds([7, 7, 8], [{"seed": 7}]) == [7, 8]
    with pytest.raises(ValueError):
        missing_seeds([7, 8], [{"seed": 9}])


@pytest.fixture(scope="module")
def two_trials():
    """The only two trials of this file (one tracker each, ~7 s apiece), of the same seed."""
    return run_trial(BASE, 12345, trackers=("paper",)), run_trial(BASE, 12345, trackers=("paper",))


@pytest.mark.slow
def test_a_trial_is_a_pure_function_of_world_and_seed(two_trials):
    first, again = two_trials
    assert first == again
    assert json.loads(json.dumps(first)) == first
    assert first["draws"] == perturbed_scenario(BASE, np.random.default_rng(12345))[1]
    assert "error" not in first and set(first["trackers"]) == {"paper"}
    o = first["trackers"]["paper"]
    assert o["least_clearance_m"] == min(o["min_clearance_m"].values())


@pytest.mark.slow
def test_a_trial_names_the_solver_of_its_plan_and_it_is_convex(two_trials):
    planner = two_trials[0]["planner"]
    assert (planner["model"], planner["solver"], planner["method"]) == (
        "pendulum",
        "closed form",
        "SCP",
    )


def bad_world(tmp_path):
    path = tmp_path / "world.yaml"
    path.write_text("cable:\n  lenght: 1.0\n")
    return ["--world", str(path)]


BAD_INPUT = {
    "--trials 0": lambda tmp: ["--trials", "0"],
    "--jobs 0": lambda tmp: ["--trials", "1", "--jobs", "0"],
    "--seed -1": lambda tmp: ["--trials", "1", "--seed", "-1"],
    "unknown world key": lambda tmp: ["--trials", "1", *bad_world(tmp)],
}


@pytest.mark.parametrize("name", list(BAD_INPUT))
def test_bad_input_is_one_line_exit_2_and_nothing_written(tmp_path, capsys, name):
    out = tmp_path / "sweep.json"
    code = cli.main(["sweep", *BAD_INPUT[name](tmp_path), "--json", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and "error" in err
    assert not out.exists()


def test_unknown_world_key_is_named(tmp_path, capsys):
    cli.main(["sweep", "--trials", "1", *bad_world(tmp_path), "--json", str(tmp_path / "s.json")])
    assert "cable.lenght" in capsys.readouterr().err


def test_perturbed_fields_are_world_fields():
    for path in PERTURBATIONS:
        head, field = path.split(".")
        assert field in {f.name for f in dataclasses.fields(getattr(BASE, head))}
