"""World files: strict typed loading, and one-line errors with exit status 2 for bad ones."""

import dataclasses

import pytest

from quadload_drake.cli import main
from quadload_drake.common.errors import InputError
from quadload_drake.world import World, load_scenario, load_world, replace_field, world_to_yaml


def test_default_world_is_hummingbird_and_round_trips(tmp_path):
    path = tmp_path / "w.yaml"
    path.write_text(world_to_yaml(World()))
    assert load_world(path) == load_world("hummingbird") == World()


def test_partial_file_overrides_only_what_it_names(tmp_path):
    path = tmp_path / "w.yaml"
    path.write_text("cable: {length: 0.8}\nload: {mass: 0.05}\n")
    world = load_world(path)
    assert world.cable.length == 0.8 and world.load.mass == 0.05
    assert world.quadrotor == World().quadrotor


def test_a_loaded_world_is_frozen_and_a_change_is_a_new_world(tmp_path):
    """The truth and the lab's belief of a file are Worlds of frozen sections (the world's own
    classes): a change is a copy (``replace_field``), the world it came from stays as it was."""
    path = tmp_path / "w.yaml"
    path.write_text("cable: {length: 0.8}\nlab: {load: {mass: 0.05}}\n")
    scenario = load_scenario(path)
    for world in (scenario.truth, scenario.lab, World()):
        assert type(world) is World
        for field in dataclasses.fields(World):
            section = getattr(world, field.name)
            if dataclasses.is_dataclass(field.type):
                assert type(section) is field.type
                with pytest.raises(dataclasses.FrozenInstanceError):
                    setattr(section, dataclasses.fields(section)[0].name, 1.0)
            with pytest.raises(dataclasses.FrozenInstanceError):
                setattr(world, field.name, section)
    longer = replace_field(scenario.truth, "cable.length", 1.0)
    assert longer.cable.length == 1.0 and scenario.truth.cable.length == 0.8
    assert longer.load == scenario.truth.load and scenario.lab.load.mass == 0.05


BAD = {
    "unknown key": ("quadrotor: {mass: 0.5, masss: 1}\n", "quadrotor.masss"),
    "unknown section": ("rotor: {mass: 0.5}\n", "rotor"),
    "wrong type": ("load: {mass: heavy}\n", "load.mass"),
    "negative length": ("cable: {length: -1.0}\n", "cable.length"),
    "negative mass": ("load: {mass: -0.07}\n", "load.mass"),
    "zero mass": ("quadrotor: {mass: 0}\n", "quadrotor.mass"),
    "load under ground": ("hover: {z: 0.9}\n", "hover.z"),
    "not a mapping": ("- 1\n- 2\n", "world"),
    "swing-up too long": ("mission: {tf: 31}\n", "mission.tf"),
    "rest outside the room": ("mission: {hover_beyond_m: 2.0}\n", "mission.hover_beyond_m"),
    "unknown tracker": ("mission: {tracker: mpc}\n", "mission.tracker"),
    "unknown lab key": ("lab: {cable: {lenght: 1.0}}\n", "lab.cable.lenght"),
    "a key given twice": (
        "load: {mass: 0.07}\nload: {mass: 0.09}\n",
        "the key 'load' is given twice",
    ),
    "a nested key given twice": ("load:\n  mass: 0.07\n  mass: 0.09\n", "'mass' is given twice"),
    "a lab that is no mapping": ("lab: 0\n", "'lab' must be a mapping"),
    "hover altitude not a number": ("hover: {z: .nan}\n", "hover.z"),
    "gust not a number": ("gust: {peak_speed: .nan}\n", "gust.peak_speed"),
    "negative seed": ("motion_capture: {seed: -1}\n", "motion_capture.seed"),
    "seed beyond 32 bits": (
        "motion_capture: {seed: 99999999999999999999}\n",
        "motion_capture.seed",
    ),
    "window behind the start": ("window: {wall_y: -1.0}\n", "window.wall_y"),
    "start past the wall": ("hover: {y: 3.0}\n", "behind the start (hover.y 3.0 m"),
    "cable shorter than the load": ("cable: {length: 0.02}\n", "cable.length"),
    "gap below the ground": ("window: {gap_bottom: -0.5}\n", "window.gap_bottom"),
}


def test_an_exponent_without_a_point_is_a_number(tmp_path):
    """YAML 1.1 would read 1e-3 as text; a world file reads it as Drake's YAML 1.2 does."""
    path = tmp_path / "w.yaml"
    path.write_text("motion_capture: {noise_std: 1e-3, latency_s: 2E-2}\n")
    world = load_world(path)
    assert (world.motion_capture.noise_std, world.motion_capture.latency_s) == (0.001, 0.02)


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_world_is_one_line_exit_2_and_writes_nothing(case, tmp_path, capsys):
    text, field = BAD[case]
    world = tmp_path / "bad.yaml"
    world.write_text(text)
    out = tmp_path / "log.csv"
    assert main(["idflight", "--world", str(world), "--csv", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and field in err and "Traceback" not in err
    assert not out.exists()


def test_missing_world_file_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_world(tmp_path / "nope.yaml")
