"""The mistakes a newcomer to the lab made on the way (issue 25): each named for what it is,
refused before any work where it is bad input, and nothing written then."""

import pytest

from quadload_drake import cli
from quadload_drake.identification.logs import write_log

SWAPPED = "y_Q=y_P,z_Q=z_P,y_P=y_Q,z_P=z_Q"  # the quad's columns read as the load's


@pytest.fixture(scope="module")
def flight_csv(tmp_path_factory, hummingbird_flight):
    return write_log(tmp_path_factory.mktemp("mistakes") / "flight.csv",
                     hummingbird_flight.flight_log())


def test_quad_and_load_swapped_is_refused_naming_the_swap(flight_csv, tmp_path, capsys):
    out = tmp_path / "loes.json"
    assert cli.main(["identify", str(flight_csv), "--columns", SWAPPED, "--json", str(out)]) == 2
    err = capsys.readouterr().err
    assert "swapped" in err and "K = +" in err and err.count("\n") == 1 and not out.exists()


@pytest.mark.parametrize("verb", [["plan", "--csv", "{tmp}/plan.csv"],
                                  ["fly", "--json", "{tmp}/fly.json"]])
def test_a_positive_gain_given_to_plan_or_fly_is_refused_naming_the_swap(verb, tmp_path, capsys):
    argv = [a.format(tmp=tmp_path) for a in verb] + ["--loes", "18.3,13.7,0.05"]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert "swapped" in err and err.count("\n") == 1 and list(tmp_path.iterdir()) == []
