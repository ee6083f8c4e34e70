"""Narrow windows: the rehearsal before take-off, the stage-III dive, and the honest refusal.

The 0.8 m gap is narrower than the 1.0 m cable; the lab knows the world exactly here (its model
is the truth, so the rehearsal differs from the flight by the markers' noise alone)."""

import json

import numpy as np
import pytest

from quadload_drake import cli
from quadload_drake.flights.window_flight import fly_window, fly_window_dives, on_event_grid
from quadload_drake.geometry.clearance import clearances
from quadload_drake.identification.loes import Loes
from quadload_drake.mission import PASS_CLEARANCE_M, evaluate_flight, plan_mission
from quadload_drake.mission.rehearsal import (
    GROUND_CLEARANCE_M,
    REHEARSAL_HOVER_S,
    REHEARSED_AFTER_TF_S,
    rehearsal_hover,
    rehearsal_world,
    rehearse,
)
from quadload_drake.mission.verdict import REHEARSAL_CUSHION_M, fit_check
from quadload_drake.planning.terminal import CLEARANCE_ENOUGH
from quadload_drake.systems.plant import PlantState, load_position
from quadload_drake.world import Scenario, World, replace_field

NOMINAL_LOES = Loes(K=-0.976, wn=3.11, zeta=0.006)  # as identified on the hummingbird world


def gap(height):
    return replace_field(World(), "window.gap_height", height)


@pytest.fixture(scope="module")
def narrow():
    """The 0.8 m gap: the mission's plan, its rehearsal, and the flight it judged."""
    world = gap(0.8)
    chosen = plan_mission(world, NOMINAL_LOES)
    flight = fly_window(
        world,
        chosen.plan,
        NOMINAL_LOES,
        z_cruise=chosen.z_cruise,
        replanner=chosen.replanner,
        dive=chosen.dive_m,
    )
    return world, chosen, evaluate_flight(world, flight, chosen.plan)


@pytest.mark.slow
def test_a_gap_narrower_than_the_cable_is_planned_and_passed(narrow):
    world, chosen, outcome = narrow
    required = PASS_CLEARANCE_M + world.mission.clearance_allowance_m
    assert chosen.verdict.go, chosen.refusal
    assert chosen.verdict.rehearsal.least_clearance_m >= required
    assert outcome.passed, outcome.cause
    assert not outcome.contacts


@pytest.mark.slow
def test_the_rehearsal_predicts_the_flight_to_the_noise(narrow):
    """The lab's model is the truth here: the flown least clearance is the rehearsal's within
    a centimetre (the markers' 1 mm noise through the estimator and the tracker)."""
    _, chosen, outcome = narrow
    flown = min(outcome.min_clearance_m.values())
    assert flown == pytest.approx(chosen.verdict.rehearsal.least_clearance_m, abs=0.01)


@pytest.mark.slow
def test_the_rehearsal_is_translation_invariant_in_altitude(narrow):
    """Raising the whole flight by δ moves every state by δ in z and changes nothing else; the
    clearances then change by at most δ (exactly δ where the nearest wall point is on an edge's
    face): what lets one rehearsal choose the balanced altitude."""
    world, chosen, _ = narrow
    delta = 0.03
    low, high = (
        fly_window(
            Scenario(rehearsal_world(world), world),
            chosen.plan,
            NOMINAL_LOES,
            z_cruise=z,
            replanner=chosen.replanner,
            dive=chosen.dive_m,
        )
        for z in (chosen.z_cruise, chosen.z_cruise + delta)
    )
    shift = high.state - low.state  # (to rounding, grown through a closed loop: 1e-4)
    assert np.allclose(shift[:, 1], delta, atol=1e-4)
    assert np.allclose(np.delete(shift, 1, axis=1), 0.0, atol=1e-3)
    assert np.allclose(np.delete(shift[:, :5], 1, axis=1), 0.0, atol=1e-4)
    edges = [flight.clearance["min_clearance_by_edge_m"] for flight in (low, high)]
    assert -delta - 1e-9 <= edges[1]["upper"] - edges[0]["upper"] < 0.0
    assert 0.0 < edges[1]["lower"] - edges[0]["lower"] <= delta + 1e-9
    lowest = [np.min(load_position(flight.state)[1]) for flight in (low, high)]
    assert lowest[1] - lowest[0] == pytest.approx(delta, abs=1e-4)  # (what the ground check uses)


@pytest.mark.slow
def test_a_dive_the_balancing_climb_lifts_off_the_ground_is_taken():
    """0.7 m: the mission takes the 0.5 m dive. Rehearsed from an altitude where that dive brings
    the load 1 cm under the ground margin, it is still taken: the balancing then climbs by more
    than that, and the climb lifts the load's lowest point by exactly as much (translation
    invariance), so the dive is judged at the altitude it will fly."""
    world = gap(0.7)
    chosen = plan_mission(world, NOMINAL_LOES)
    taken = chosen.verdict.rehearsal
    assert chosen.verdict.go and taken.dive_m == 0.5 and taken.lowest_load_m >= GROUND_CLEARANCE_M
    start = taken.z_cruise - (taken.lowest_load_m - GROUND_CLEARANCE_M) - 0.01
    required = PASS_CLEARANCE_M + world.mission.clearance_allowance_m
    again = rehearse(
        world,
        chosen.plan,
        NOMINAL_LOES,
        z_cruise=start,
        dives=(0.25, 0.5),
        required=required,
        enough=max(required + REHEARSAL_CUSHION_M, CLEARANCE_ENOUGH),
    )
    assert again.dive_m == 0.5 and again.z_cruise > start
    at_start = taken.lowest_load_m - (taken.z_cruise - start)  # 1 cm under the margin
    assert again.lowest_load_m == pytest.approx(at_start + again.z_cruise - start, abs=1e-4)
    assert again.lowest_load_m >= GROUND_CLEARANCE_M and again.least_clearance_m >= required


@pytest.mark.slow
def test_the_rehearsal_is_time_invariant_in_its_hover(narrow):
    """A noise-free hover at rest changes nothing: the rehearsal's short stage I gives the
    clearances of the mission's own 3 s one."""
    world, chosen, _ = narrow
    rehearsed = chosen.verdict.rehearsal
    assert world.mission.start > REHEARSAL_HOVER_S + 1.0
    short, full = (
        fly_window(
            Scenario(rehearsal_world(lab), lab),
            chosen.plan,
            NOMINAL_LOES,
            z_cruise=rehearsed.z_cruise,
            replanner=chosen.replanner,
            dive=rehearsed.dive_m,
            duration=lab.mission.start + chosen.plan.tf + REHEARSED_AFTER_TF_S,
        )
        for lab in (replace_field(world, "mission.start", REHEARSAL_HOVER_S), world)
    )
    for edge, least in full.clearance["min_clearance_by_edge_m"].items():
        assert short.clearance["min_clearance_by_edge_m"][edge] == pytest.approx(least, abs=1e-9)


def test_the_short_hover_and_the_branching_are_used_only_on_their_event_grids():
    """A rehearsal's hover is cut only by whole periods of every event, and dives are branched
    only where every event is on the millisecond grid; other worlds fly the whole of each."""
    world = World()
    assert rehearsal_hover(world) == REHEARSAL_HOVER_S and on_event_grid(world)
    at_24_hz = replace_field(world, "command_link.rate_hz", 24.0)  # 2.8 s is 67.2 periods
    assert rehearsal_hover(at_24_hz) == world.mission.start
    assert not on_event_grid(replace_field(world, "attitude_loop.rate_hz", 400.0))


@pytest.mark.slow
def test_flights_branched_before_stage_three_are_the_flights_flown_whole(narrow):
    """One context flown to just before the earliest stage III, cloned and flown on with each
    dive, with or without a slack phase, gives each one's own flight (to the restarted
    integrator's error)."""
    world, chosen, _ = narrow
    world = replace_field(
        replace_field(world, "mission.start", REHEARSAL_HOVER_S), "mission.slack_phase_s", 0.1
    )
    scenario, stages = (
        Scenario(rehearsal_world(world), world),
        ((0.0, False), (0.25, False), (0.5, True)),
    )
    duration = REHEARSAL_HOVER_S + chosen.plan.tf + REHEARSED_AFTER_TF_S
    branched = fly_window_dives(
        scenario,
        chosen.plan,
        NOMINAL_LOES,
        z_cruise=chosen.z_cruise,
        stages=stages,
        duration=duration,
        replanner=chosen.replanner,
    )
    for (dive, slack), flight in zip(stages, branched):
        whole = fly_window(
            scenario,
            chosen.plan,
            NOMINAL_LOES,
            z_cruise=chosen.z_cruise,
            duration=duration,
            replanner=chosen.replanner,
            dive=dive,
            slack=slack,
        )
        np.testing.assert_array_equal(flight.t, whole.t)
        np.testing.assert_allclose(flight.state, whole.state, atol=1e-4)
        for edge, least in whole.clearance["min_clearance_by_edge_m"].items():
            assert flight.clearance["min_clearance_by_edge_m"][edge] == pytest.approx(
                least, abs=1e-6
            )


@pytest.mark.slow
def test_a_stage_three_dive_lowers_the_quads_crossing(narrow):
    """With the altitude reference dropped in stage III the quad crosses lower than the load
    did: the upper edge's clearance grows with the dive, the lower edge's is the load's at its
    crossing, before the dive acts."""
    world, chosen, _ = narrow
    level, dived = (
        rehearse(
            world, chosen.plan, NOMINAL_LOES, z_cruise=chosen.z_cruise, balance=False, dives=(d,)
        )
        for d in (0.0, 0.25)
    )
    assert dived.by_edge_m["upper"] > level.by_edge_m["upper"] + 0.03
    assert dived.by_edge_m["lower"] == pytest.approx(level.by_edge_m["lower"], abs=5e-3)


@pytest.mark.slow
def test_a_gap_that_cannot_be_passed_is_refused_before_stage_two(tmp_path):
    """0.5 m: the load at the largest swing the cable allows is still too low at its crossing.
    Refused, with the rehearsal's numbers, and ``fly`` exits 3 without flying."""
    world_file, out = tmp_path / "narrow.yaml", tmp_path / "out.json"
    world_file.write_text("window: {gap_height: 0.5}\n")
    assert (
        cli.main(
            ["fly", "--world", str(world_file), "--loes", "-0.976,3.11,0.006", "--json", str(out)]
        )
        == 3
    )
    outcome = json.loads(out.read_text())
    assert outcome["refused"] and outcome["min_clearance_m"] is None
    assert "rehearsed least clearance" in outcome["reason"]


@pytest.mark.parametrize("roll", [0.0, 0.3, -0.6])
def test_the_fit_limit_is_the_gap_a_level_quad_clears_by_the_required_margin(roll):
    """In a gap as high as the fit check's limit, the quad level at the gap's middle clears both
    edges by exactly the required margin; rolled, it clears by less (the limit is necessary)."""
    world = gap(0.8)
    required = PASS_CLEARANCE_M + world.mission.clearance_allowance_m
    _, need, _, _ = fit_check(world)
    world = gap(need)
    x = PlantState(np.zeros(10))
    x.y_Q, x.z_Q, x.phi = world.window.wall_y, world.window.gap_bottom + 0.5 * need, roll
    x.r, x.theta = world.cable.length, np.pi / 2  # the cable and load held out of the wall's way
    quad = clearances(world, x[:])[0]
    if roll == 0.0:
        assert quad == pytest.approx(required, abs=1e-9)
    else:
        assert quad < required
    assert fit_check(gap(need))[2] and not fit_check(gap(need - 1e-3))[2]


def test_a_gap_no_body_fits_is_refused_before_any_plan_is_searched():
    """A 0.15 m gap: refused by the fit check, with its numbers, and nothing planned."""
    chosen = plan_mission(gap(0.15), NOMINAL_LOES)
    assert chosen.refused and chosen.plan is None and chosen.verdict is None
    assert "15.0 cm high" in chosen.refusal and "20.0 cm" in chosen.refusal


@pytest.mark.slow
def test_a_pass_that_brings_the_load_near_the_ground_is_refused(tmp_path):
    """The gap 0.3 m up: the load hanging from a quad in the gap is within 10 cm of the ground."""
    world_file, out = tmp_path / "low.yaml", tmp_path / "out.json"
    world_file.write_text("window: {gap_bottom: 0.3}\n")
    assert (
        cli.main(
            ["fly", "--world", str(world_file), "--loes", "-0.976,3.11,0.006", "--json", str(out)]
        )
        == 3
    )
    assert "above the ground" in json.loads(out.read_text())["reason"]


@pytest.mark.parametrize("dive", ["-0.1", "nan"])
def test_a_negative_or_non_finite_dive_is_bad_input(dive, tmp_path, capsys):
    assert (
        cli.main(
            [
                "fly",
                "--loes",
                "-0.976,3.11,0.006",
                "--dive",
                dive,
                "--json",
                str(tmp_path / "out.json"),
            ]
        )
        == 2
    )
    assert "--dive" in capsys.readouterr().err
    assert not (tmp_path / "out.json").exists()
