"""The lab's beliefs checked against its own identification before take-off (issue 25, item 3):
a mis-measured cable and a mis-weighed load are refused, naming both numbers; the nominal world
and the sweep's lab (cable ±1 cm, masses ±3 g) fly."""

import json

import numpy as np
import pytest

from quadload_drake.common.errors import InputError
from quadload_drake.flights.identification_flight import fly_identification
from quadload_drake.identification import identify
from quadload_drake.identification.loes import Loes
from quadload_drake.mission import plan_mission
from quadload_drake.mission.beliefs import (
    Evidence,
    belief_checks,
    evidence_of,
    identified_length,
    read_loes,
)
from quadload_drake.sweep.runner import perturbed_scenario
from quadload_drake.world import Scenario, World, replace_field


def identified(scenario):
    """The LOES and the evidence of the scenario's identification flight (the truth flown, the
    lab's controller): what the lab knows."""
    log = fly_identification(scenario).flight_log()
    estimate = identify(log, f_max=scenario.lab.chirp.f_max)
    return estimate.loes, evidence_of(estimate, log, scenario.lab)


@pytest.mark.parametrize("believed", [0.9, 0.8, 0.5])
def test_a_mis_measured_cable_is_refused_naming_both_lengths(believed):
    """Truth 1.0 m: the identified pendulum says about 1.0 m, the lab's tape says less; the
    mission is refused before any search, naming both and the cable to re-measure."""
    truth = World()
    lab = replace_field(truth, "cable.length", believed)
    loes, evidence = identified(Scenario(truth, lab))
    value, limit, ok, _ = belief_checks(lab, loes, evidence)["cable"]
    assert not ok and value == pytest.approx(1.0 - believed, abs=0.01) and limit < 0.05
    mission_plan = plan_mission(lab, loes, evidence=evidence)
    assert mission_plan.refused and mission_plan.plan is None
    assert f"cable is {believed:.3f} m" in mission_plan.refusal
    assert "identified pendulum is 1.00" in mission_plan.refusal
    assert "re-measure the cable" in mission_plan.refusal


def test_a_mis_weighed_load_is_refused_by_the_hover_sag():
    """Truth load 0.14 kg, weighed 0.07 kg: the PD without integral action hovers
    g(m/m_lab − 1)/kp_z ≈ 7.5 cm low in the identification log; refused, both masses named."""
    truth = replace_field(World(), "load.mass", 0.14)
    lab = replace_field(truth, "load.mass", 0.07)
    loes, evidence = identified(Scenario(truth, lab))
    sag = evidence.hover_reference_z_m - evidence.hover_z_m
    assert sag == pytest.approx(9.81 * (0.64 / 0.57 - 1) / 16.0, abs=0.005)
    value, _, ok, _ = belief_checks(lab, loes, evidence)["mass"]
    assert not ok and value == pytest.approx(0.07, abs=0.005)
    mission_plan = plan_mission(lab, loes, evidence=evidence)
    assert mission_plan.refused and "lifts 0.64" in mission_plan.refusal
    assert "0.570 kg" in mission_plan.refusal and "re-weigh the load" in mission_plan.refusal


@pytest.mark.parametrize("seed", [None, 0, 1, 2, 3, 4, 5])
def test_the_nominal_world_and_the_sweeps_labs_pass_the_belief_checks(seed):
    """The default world (seed None) and the sweep's perturbed scenarios: the truth's cable
    0.95–1.05 m and load 0.049–0.091 kg, the lab's measurement ±1 cm, ±3 g."""
    scenario = (
        Scenario(World(), World())
        if seed is None
        else perturbed_scenario(World(), np.random.default_rng(seed))[0]
    )
    loes, evidence = identified(scenario)
    checks = belief_checks(scenario.lab, loes, evidence)
    assert set(checks) == {"cable", "mass"}
    for name, (value, limit, ok, _) in checks.items():
        assert ok and value < 0.5 * limit, name


def test_the_identified_length_corrects_the_swings_amplitude(hummingbird_flight):
    """On the default world (1 m cable) g/ω_n² reads 1.3 % long; the correction by |K| brings the
    identified pendulum within 0.5 %."""
    estimate = identify(hummingbird_flight.flight_log(), f_max=0.7)
    assert estimate.loes.pendulum_length == pytest.approx(1.013, abs=0.003)
    assert identified_length(estimate.loes, 9.81) == pytest.approx(1.0, rel=0.005)
    assert 0 < estimate.wn_std < 0.01


def test_a_loes_given_as_numbers_checks_the_cable_alone():
    lab = World()
    checks = belief_checks(lab, Loes(-0.976, 3.11, 0.0056))
    assert set(checks) == {"cable"} and checks["cable"][2]
    assert not belief_checks(lab, Loes(-1.3477, 4.1268, 0.0634))["cable"][2]  # paper's Eq 24


def test_the_verdict_records_the_belief_checks():
    """The verdict's checks hold the beliefs' numbers, first, and a wrong one is its reason."""
    from quadload_drake.mission.verdict import preflight

    lab = World()
    loes = Loes(-0.976, 3.11, 0.0056)
    plan = plan_mission(lab, loes).plan
    short = replace_field(lab, "cable.length", 0.9)
    verdict = preflight(short, loes, plan, z_cruise=1.7, evidence=Evidence(0.002, 1.499, 1.5))
    assert list(verdict.checks)[:2] == ["cable", "mass"]
    assert not verdict.go and verdict.reason.startswith("the lab's cable is 0.900 m")
    assert verdict.rehearsal is None


def test_loes_reads_numbers_or_the_identification_file(tmp_path):
    assert read_loes("-0.976,3.11,0.0056") == (Loes(-0.976, 3.11, 0.0056), Evidence())
    path = tmp_path / "loes.json"
    path.write_text(
        json.dumps(
            {
                "K": -0.976,
                "wn": 3.11,
                "zeta": 0.0056,
                "b1": 0.0,
                "wn_std": 0.002,
                "hover_z_m": 1.49,
                "hover_reference_z_m": 1.5,
            }
        )
    )
    assert read_loes(str(path)) == (Loes(-0.976, 3.11, 0.0056), Evidence(0.002, 1.49, 1.5))
    for text in ("nothing.json", "{}"):
        bad = tmp_path / "bad.json"
        bad.write_text(text)
        with pytest.raises(InputError):
            read_loes(str(bad) if text == "{}" else str(tmp_path / text))


def test_plan_mission_refuses_a_mis_measured_cable_from_the_lab_chain(
    tmp_path, capsys, monkeypatch
):
    """The lab chain on truth 1.0 m, lab 0.9 m: idflight, identify, plan --mission exits 3 with
    the cable named on stderr, and mission.json records the refusal and the cable check."""
    from quadload_drake.cli import main

    monkeypatch.chdir(tmp_path)
    (tmp_path / "w.yaml").write_text("lab: {cable: {length: 0.9}}\n")
    world = ["--world", "w.yaml"]
    assert main(["idflight", *world, "--csv", "f.csv"]) == 0
    assert main(["identify", "f.csv", *world, "--json", "loes.json"]) == 0
    capsys.readouterr()
    assert main(["plan", "--loes", "loes.json", *world, "--mission", "m"]) == 3
    assert "re-measure the cable" in capsys.readouterr().err
    data = json.loads((tmp_path / "m" / "mission.json").read_text())
    assert data["refused"] and data["binding"]["check"] == "cable"
    assert data["binding"]["value"] == pytest.approx(0.1, abs=0.01)


def test_fly_loes_reads_the_identification_file_and_checks_the_beliefs(tmp_path, capsys):
    """fly --loes FILE takes identify's JSON with its evidence: a lab that weighed its load at
    half its mass, against a log that hovered 7.5 cm low, is refused before take-off (exit 3)."""
    from quadload_drake.cli import main

    loes, world, out = tmp_path / "loes.json", tmp_path / "w.yaml", tmp_path / "o.json"
    loes.write_text(
        json.dumps(
            {
                "K": -0.976,
                "wn": 3.11,
                "zeta": 0.0056,
                "wn_std": 0.002,
                "hover_z_m": 1.425,
                "hover_reference_z_m": 1.5,
            }
        )
    )
    world.write_text("load: {mass: 0.14}\nlab: {load: {mass: 0.07}}\n")
    assert main(["fly", "--loes", str(loes), "--world", str(world), "--json", str(out)]) == 3
    outcome = json.loads(out.read_text())
    assert outcome["refused"] and "re-weigh the load" in outcome["reason"]
    assert "REFUSED" in capsys.readouterr().out


def test_plan_mission_takes_the_loes_of_a_spec_file(tmp_path, capsys):
    """--spec FILE with a loes: section alone gives the mission its LOES (recorded as given)."""
    from quadload_drake.cli import main

    spec, world, folder = tmp_path / "spec.yaml", tmp_path / "w.yaml", tmp_path / "m"
    spec.write_text("loes: {K: -0.976, wn: 3.11, zeta: 0.0056}\n")
    world.write_text("cable: {length: 0.8}\n")  # (refused by its cable: no planning needed)
    assert main(["plan", "--spec", str(spec), "--world", str(world), "--mission", str(folder)]) == 3
    data = json.loads((folder / "mission.json").read_text())
    assert data["loes"] == {"K": -0.976, "wn": 3.11, "zeta": 0.0056, "b1": 0.0}
    assert data["binding"]["check"] == "cable" and data["identification"]["source"] == str(spec)
    assert "cable is 0.800 m" in capsys.readouterr().err


def test_the_hover_is_read_before_the_chirp_not_over_a_landing(hummingbird_flight):
    """A log that lifts off over its first 1.5 s and lands over its last 5 s: the hover evidence
    is read from 1 s to the chirp's end (the world's chirp timing), as on the clean log."""
    import dataclasses

    log = hummingbird_flight.flight_log()
    world = World()
    clean = evidence_of(identify(log, f_max=0.7), log, world)
    t = log.t - log.t[0]
    z = np.where(t < 1.5, 1.5 * t / 1.5, log.z_Q)  # lift-off from the ground
    z = np.where(t > t[-1] - 5.0, 0.1, z)  # landed
    landed = dataclasses.replace(log, z_Q=z)
    evidence = evidence_of(identify(landed, f_max=0.7), landed, world)
    assert evidence.hover_z_m == pytest.approx(clean.hover_z_m, abs=1e-3)  # 0.16 % of mass
    assert abs(evidence.hover_z_m - 1.5) < 0.002


def test_the_hover_is_compared_with_the_planned_worlds_altitude():
    """identify given another world's hover.z (1.5 m) than the one the log flew and the mission
    plans on (1.2 m): the check compares the log's hover with the planned world's hover.z."""
    lab = replace_field(World(), "hover.z", 1.2)
    value, _, ok, reason = belief_checks(
        lab, Loes(-0.976, 3.11, 0.0056), Evidence(0.002, 1.2018, 1.5)
    )["mass"]
    assert ok and value < 0.005, reason


@pytest.mark.parametrize("logged, planned", [(1.5, 1.2), (1.2, 1.5)])
def test_an_altitude_no_mass_explains_is_named_a_mismatch(logged, planned):
    """A log hovering 30 cm off the planned hover.z would lift 0.29 or 0.85 kg of a weighed
    0.57: an altitude or frame mismatch, not a load to re-weigh."""
    lab = replace_field(World(), "hover.z", planned)
    _, _, ok, reason = belief_checks(
        lab, Loes(-0.976, 3.11, 0.0056), Evidence(0.002, logged, planned)
    )["mass"]
    assert not ok and "altitude or frame mismatch" in reason and "re-weigh" not in reason
    assert f"planned world's {planned:g} m hover.z" in reason


def test_plan_mission_on_a_lab_hovering_lower_flies_from_identify_without_its_world(
    tmp_path, capsys
):
    """The README chain on a world with hover.z 1.2 m whose identify step is not given --world:
    the masses are right, the plan is not refused."""
    from quadload_drake.cli import main

    world = tmp_path / "lab12.yaml"
    world.write_text("hover: {z: 1.2}\n")
    csv, loes, folder = tmp_path / "f12.csv", tmp_path / "l12.json", tmp_path / "m12"
    assert main(["idflight", "--world", str(world), "--csv", str(csv)]) == 0
    assert main(["identify", str(csv), "--json", str(loes)]) == 0
    capsys.readouterr()
    code = main(
        ["plan", "--loes", str(loes), "--world", str(world), "--mission", str(folder), "--quiet"]
    )
    assert code == 0, capsys.readouterr().err
    assert not json.loads((folder / "mission.json").read_text()).get("refused")
