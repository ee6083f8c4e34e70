"""What the lab knows is kept apart from the simulated truth: the world file's ``lab:`` mapping,
the systems each side builds, and a truth the lab does not know reaching the plan only through
identification."""

import numpy as np
import pytest

from quadload_drake.cli import main
from quadload_drake.common.errors import InputError
from quadload_drake.flights.identification_flight import build_identification_flight
from quadload_drake.identification.loes import Loes
from quadload_drake.mission import plan_mission, run_mission
from quadload_drake.systems.motion_capture import tracking_filter
from quadload_drake.world import (
    CommandLink,
    Load,
    MotionCapture,
    Scenario,
    World,
    lab_differences,
    load_scenario,
)

WRONG_LAB = """\
load: {mass: 0.09}
command_link: {delay_s: 0.035}
lab:
  load: {mass: 0.07}
  command_link: {delay_s: 0.02}
"""


def test_the_lab_mapping_overrides_only_what_it_names(tmp_path):
    path = tmp_path / "w.yaml"
    path.write_text(WRONG_LAB)
    scenario = load_scenario(path)
    assert scenario.truth.load.mass == 0.09 and scenario.lab.load.mass == 0.07
    assert (
        scenario.truth.command_link.delay_s == 0.035 and scenario.lab.command_link.delay_s == 0.02
    )
    assert scenario.lab.cable == scenario.truth.cable == World().cable  # left out: believed as is
    assert lab_differences(scenario) == {"load": {"mass": 0.07}, "command_link": {"delay_s": 0.02}}


def test_the_world_verb_prints_truth_and_lab_and_loads_back(tmp_path, capsys):
    path = tmp_path / "w.yaml"
    path.write_text(WRONG_LAB)
    assert main(["world", "--world", str(path)]) == 0
    printed = tmp_path / "printed.yaml"
    printed.write_text(capsys.readouterr().out)
    assert "lab:" in printed.read_text()
    assert load_scenario(printed) == load_scenario(path)


@pytest.mark.parametrize(
    "text, field",
    [
        ("lab: {load: {mas: 0.07}}\n", "lab.load.mas"),
        ("lab: {cable: {length: -1}}\n", "cable.length"),
        ("lab: [1, 2]\n", "lab"),
        ("lab: {mission: {start: 4.0}}\n", "lab.mission"),
        ("lab: {gust: {peak_speed: 1.0}}\n", "lab.gust"),
        ("lab: {motion_capture: {seed: 3}}\n", "lab.motion_capture.seed"),
    ],
)
def test_a_bad_lab_mapping_is_an_input_error_naming_the_field(text, field, tmp_path):
    path = tmp_path / "w.yaml"
    path.write_text(text)
    with pytest.raises(InputError, match=field.replace(".", r"\.")):
        load_scenario(path)


def test_the_desktop_systems_read_the_lab_and_the_vehicle_the_truth():
    """The PD lifts the mass the lab weighed and the estimator is tuned to the noise the lab
    believes; the plant carries the true load and the cameras add the true noise."""
    truth = World(
        load=Load(mass=0.09),
        command_link=CommandLink(delay_s=0.035),
        motion_capture=MotionCapture(noise_std=0.003),
    )
    lab = World()
    _, handles = build_identification_flight(Scenario(truth, lab))
    assert handles.controller.command(0.0, 0.0)[0] == pytest.approx(lab.total_mass * lab.gravity)
    believed = tracking_filter(1.0 / lab.motion_capture.rate_hz, lab.motion_capture.noise_std)
    np.testing.assert_array_equal(handles.estimator.A(), believed.A())
    np.testing.assert_array_equal(handles.estimator.B(), believed.B())
    assert handles.plant.world is truth
    # the link delays (F, φ) by the true 35 ms (7 ticks of 5 ms), not the lab's 20 ms (4 ticks);
    # Drake's DiscreteTimeDelay keeps ticks + 1 samples of each
    context = handles.link_delay.CreateDefaultContext()
    assert context.get_discrete_state_vector().size() == 2 * (7 + 1)


@pytest.mark.slow
def test_a_truth_the_lab_does_not_know_reaches_the_plan_only_through_identification():
    """The true load drag ×8, unknown to the lab: the mission's plan is the base lab's plan on
    the LOES identified from that truth, exactly; and the LOES does move a plan."""
    base = World()
    draggy = World(load=Load(drag_coefficient=8.0 * base.load.drag_coefficient))
    result = run_mission(Scenario(draggy, base), trackers=("paper",), terminal="paper")
    replanned = plan_mission(base, result.estimate.loes, terminal="paper").plan
    t = np.linspace(0.0, replanned.tf, 101)
    np.testing.assert_allclose(
        result.mission_plan.plan.reference(t), replanned.reference(t), atol=1e-9
    )
    nominal = plan_mission(base, Loes(K=-1.0, wn=3.13, zeta=0.01), terminal="paper").plan
    assert np.max(np.abs(np.subtract(nominal.reference(t), replanned.reference(t)))) > 1e-3
