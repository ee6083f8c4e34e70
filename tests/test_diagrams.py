"""The committed diagrams/ is what `quadload-drake diagrams` produces from the builders."""

from pathlib import Path

import pytest

from quadload_drake.report.diagrams import graphs

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"


GRAPHS = graphs()


@pytest.mark.parametrize("name", sorted(GRAPHS))
def test_committed_graph_is_current(name):
    text = GRAPHS[name]
    path = DIAGRAMS / f"{name}.dot"
    assert path.exists(), f"run `quadload-drake diagrams`: {path} is missing"
    assert path.read_text() == text, f"run `quadload-drake diagrams`: {path} is stale"


def test_graphs_name_every_system():
    common = ("plant", "attitude_loop", "position_pd", "mocap", "state_estimate", "command_link")
    for name in common + ("chirp", "online_identifier"):
        assert f"name={name}" in GRAPHS["identification_flight"]
    for name in common + ("mode_switcher", "step_state_log", "step_input_log", "step_mode_log"):
        assert f"name={name}" in GRAPHS["window_flight"]
