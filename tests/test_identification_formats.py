"""A flight read from a ROS 1 bag, a ROS 2 bag (sqlite3 and mcap) and a Motive CSV export
identifies, through the CLI, to the estimate of its plain CSV log; a bag's wrong topic, wrong type
or no messages is one line and exit 2."""

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from quadload_drake import cli
from quadload_drake.commands import idflight
from quadload_drake.identification.logs import write_log
from quadload_drake.identification.mocap import read_motive, swing_plane

FIXTURE = Path(__file__).parent / "data" / "motive_take.csv"
needs_rosbags = pytest.mark.skipif(
    importlib.util.find_spec("rosbags") is None,
    reason='the [ros] extra is not installed (pip install ".[ros]")',
)
TOPICS = ("--quad-topic", "/quad/pose", "--load-topic", "/load/pose")


@pytest.fixture(scope="module")
def flight(tmp_path_factory, hummingbird_flight):
    """The simulated identification flight, its plain CSV log and that log's estimate (CLI)."""
    folder = tmp_path_factory.mktemp("formats")
    record = hummingbird_flight
    csv_path = write_log(folder / "flight.csv", record.flight_log())
    return record, csv_path, identified(csv_path)


def identified(*argv):
    out = argv[0].parent / f"{argv[0].name}.json"
    assert cli.main(["identify", *map(str, argv), "--json", str(out)]) == 0
    return json.loads(out.read_text())


def assert_same_estimate(result, reference):
    for key in ("K", "wn", "zeta"):
        assert result[key] == pytest.approx(reference[key], rel=1e-9, abs=0)


@needs_rosbags
def test_idflight_writes_a_ros2_bag_that_identifies_as_its_csv(flight, tmp_path, monkeypatch):
    record, _, reference = flight
    monkeypatch.setattr(idflight, "fly_identification", lambda scenario: record)
    bag = tmp_path / "flight_bag"
    assert cli.main(["idflight", "--csv", str(tmp_path / "f.csv"), "--bag", str(bag)]) == 0
    assert_same_estimate(identified(bag, *TOPICS), reference)


@needs_rosbags
@pytest.mark.parametrize("storage", ["mcap", "ros1"])
def test_a_ros1_bag_and_a_mcap_bag_identify_as_the_csv(storage, flight, tmp_path):
    from quadload_drake.identification.rosbag import write_bag

    record, _, reference = flight
    bag = write_bag(
        tmp_path / ("flight.bag" if storage == "ros1" else "flight_mcap"),
        record.flight_log(),
        storage,
    )
    result = identified(bag, *TOPICS)
    assert_same_estimate(result, reference)
    assert (
        "aligned on header stamps" in result["source"]
        and "swing plane along (+1.000, +0.000)" in result["source"]
    )


def motive_export(path, log):
    """``log`` as a Motive export (tests/data/motive_take.csv's layout), in mm, Y up, the swing
    along Motive's Z; the quad a rigid body, the load a marker."""
    header = (
        "Format Version,1.23,Take Name,flight,Export Frame Rate,100.000000,"
        "Rotation Type,Quaternion,Length Units,Millimeters,Coordinate Space,Global"
    )
    rows = [
        header,
        "",
        ",Type," + ",".join(["Rigid Body"] * 8 + ["Marker"] * 3),
        ",Name," + ",".join(["quad"] * 8 + ["load"] * 3),
        ",ID," + ",".join(["1"] * 8 + ["2"] * 3),
        ",,"
        + ",".join(["Rotation"] * 4 + ["Position"] * 3 + ["Mean Marker Error"] + ["Position"] * 3),
        "Frame,Time (Seconds),X,Y,Z,W,X,Y,Z,,X,Y,Z",
    ]
    for i, (t, y_Q, z_Q, y_P, z_P) in enumerate(zip(log.t, log.y_Q, log.z_Q, log.y_P, log.z_P)):
        mm = [f"{1e3 * v:.17g}" for v in (y_Q, z_Q, y_P, z_P)]
        rows.append(f"{i},{t:.17g},0,0,0,1,0,{mm[1]},{mm[0]},0.0002,0,{mm[3]},{mm[2]}")
    path.write_text("\r\n".join(rows) + "\r\n")
    return path


def test_a_motive_export_identifies_as_the_csv(flight, tmp_path):
    record, _, reference = flight
    take = motive_export(tmp_path / "take.csv", record.flight_log())
    result = identified(take, "--quad-body", "quad", "--load-body", "load")
    assert_same_estimate(result, reference)
    assert "in mm, Y up" in result["source"]


def test_the_motive_fixture_reads_the_rigid_bodies_by_name_in_metres():
    """The quad's rigid body, not its marker nor its rotation; the occluded load frame bridged."""
    log = read_motive(FIXTURE, "quad", "load")
    t = np.arange(12) / 100.0
    np.testing.assert_allclose(log.z_Q, 1.5, rtol=0, atol=1e-12)
    np.testing.assert_allclose(log.y_Q, 0.02 * np.sin(2.0 * t), rtol=0, atol=1e-9)
    np.testing.assert_allclose(log.y_e, 0.1 * np.sin(3.1 * t), rtol=0, atol=2e-6)
    assert "bridged 1 missing frame " in log.repairs[0]


def test_the_swing_plane_is_the_principal_direction_of_the_relative_motion():
    """A swing along a horizontal direction 30° from x, with a smaller sway across it."""
    rng = np.random.default_rng(3)
    along, across = 0.3 * np.sin(np.linspace(0, 20, 500)), 0.01 * rng.standard_normal(500)
    heading = np.array([np.cos(np.pi / 6), np.sin(np.pi / 6)])
    normal = np.array([-heading[1], heading[0]])
    quad = np.zeros((500, 3))
    quad[:, 2] = 1.5
    load = quad + np.column_stack(
        [np.outer(along, heading) + np.outer(across, normal), -np.ones(500)]
    )
    y_Q, z_Q, y_P, z_P, said = swing_plane(quad, load, up=2)
    np.testing.assert_allclose(y_P - y_Q, along, atol=1e-3)
    assert "in x/y: the principal direction of the load's motion relative to the quad" in said


def tiny_bag(path, msgtype):
    """A ROS 2 bag whose /quad/pose and /load/pose topics are ``msgtype`` and hold no message."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    with Writer(path, version=9) as writer:
        for topic in ("/quad/pose", "/load/pose"):
            writer.add_connection(topic, msgtype, typestore=get_typestore(Stores.ROS2_HUMBLE))
    return path


@pytest.fixture(scope="module")
def bag(flight):
    from quadload_drake.identification.rosbag import write_bag

    return write_bag(flight[1].parent / "flight_bag", flight[0].flight_log())


BAD_BAGS = {
    "missing topic": (
        lambda bag, tmp: bag,
        ["--quad-topic", "/drone", "--load-topic", "/load/pose"],
        "no topic '/drone' in the bag (it has /quad/pose (geometry_msgs/msg/PoseStamped)",
    ),
    "no topic named": (lambda bag, tmp: bag, [], "name its pose topics with --quad-topic"),
    "wrong type": (
        lambda bag, tmp: tiny_bag(tmp / "s", "std_msgs/msg/String"),
        list(TOPICS),
        "topic '/quad/pose' is std_msgs/msg/String, not one of geometry_msgs/msg/PoseStamped",
    ),
    "empty bag": (
        lambda bag, tmp: tiny_bag(tmp / "e", "geometry_msgs/msg/PoseStamped"),
        list(TOPICS),
        "topic '/quad/pose' has no messages",
    ),
    "vertical axis": (
        lambda bag, tmp: bag,
        [*TOPICS, "--axis", "z"],
        "--axis z is the vertical here",
    ),
    "a CSV option": (
        lambda bag, tmp: bag,
        [*TOPICS, "--columns", "t=time"],
        "--columns does not apply",
    ),
}


@needs_rosbags
@pytest.mark.parametrize("case", BAD_BAGS)
def test_a_bad_bag_is_one_line_and_exit_2(case, bag, tmp_path, capsys):
    make, options, message = BAD_BAGS[case]
    out = tmp_path / "id.json"
    assert cli.main(["identify", str(make(bag, tmp_path)), *options, "--json", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and not out.exists()


def test_without_rosbags_a_bag_is_one_line_naming_the_extra(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "rosbags.highlevel", None)
    (tmp_path / "flight.bag").write_bytes(b"#ROSBAG V2.0\n")
    assert cli.main(["identify", str(tmp_path / "flight.bag"), *TOPICS]) == 2
    assert 'pip install "quadload-drake[ros]"' in capsys.readouterr().err
