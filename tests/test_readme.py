"""The Python examples of the README and of docs/scripting.md run as written, print what their
closing comments say they print, and show what the text claims: the pipeline identifies the
pendulum and passes the window; the identification flight swings the load near 20°."""

import math
import re
from pathlib import Path

import pytest

from quadload_drake.world import load_scenario

ROOT = Path(__file__).resolve().parent.parent


def examples(path):
    return re.findall(r"```python\n(.*?)```", path.read_text(), flags=re.S)


README_EXAMPLES = examples(ROOT / "README.md")
SCRIPTING_EXAMPLES = examples(ROOT / "docs" / "scripting.md")


def run(source, name, capsys):
    """The example's printed lines, and the lines its closing ``# ...`` comments promise."""
    exec(compile(source, name, "exec"), {})
    lines = source.rstrip().splitlines()
    promised = []
    while lines and lines[-1].startswith("# "):
        promised.insert(0, lines.pop()[2:])
    return capsys.readouterr().out.splitlines(), promised


def printed_values(lines):
    return {key: value for line in lines for key, value in re.findall(r"(\w+)=(\S+)", line)}


def test_the_readme_keeps_one_or_two_examples_and_scripting_one():
    assert 1 <= len(README_EXAMPLES) <= 2
    assert len(SCRIPTING_EXAMPLES) == 1


@pytest.mark.slow
def test_the_readme_pipeline_identifies_the_pendulum_and_passes_the_window(capsys):
    printed, promised = run(README_EXAMPLES[0], "README example 1", capsys)
    assert printed == promised and promised
    values = printed_values(printed)
    truth = load_scenario("hummingbird").truth
    K, wn, zeta = float(values["K"]), float(values["wn"]), float(values["zeta"])
    assert abs(K + 1) < 0.05  # K ≈ −1 (the sign convention)
    assert abs(wn / math.sqrt(truth.gravity / truth.cable.length) - 1) < 0.03  # ω_n ≈ √(g/L)
    assert 0 < zeta < 0.05  # a lightly damped pendulum
    assert values["passed"] == "True"
    assert float(values["least_clearance_m"]) >= 0.02  # every body 2 cm clear


def test_the_scripted_identification_flight_logs_25_s_and_swings_near_20_degrees(capsys):
    printed, promised = run(SCRIPTING_EXAMPLES[0], "docs/scripting.md example", capsys)
    assert printed == promised and promised
    samples, peak = re.fullmatch(r"(\d+) samples, peak swing ([\d.]+) rad", printed[0]).groups()
    assert int(samples) == 25 * 100 + 1  # 0 … 25 s at 100 Hz
    assert 15 < math.degrees(float(peak)) < 25
