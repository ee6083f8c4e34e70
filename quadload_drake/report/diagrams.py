"""Each flight builder's Drake diagram as Graphviz text (``GetGraphvizString``), and its files.

``graphs`` gives the text, made independent of the process (``normalized``); ``graph_files``
the .dot files and, where graphviz's ``dot`` is installed, the .svg drawings.

See docs/method.md#the-flight-diagram.
"""

import re
import shutil
import subprocess

from quadload_drake.flights.identification_flight import build_identification_flight
from quadload_drake.flights.window_flight import build_window_flight
from quadload_drake.identification.loes import PAPER_LOES
from quadload_drake.planning.collocation import plan_swing
from quadload_drake.planning.spec import SwingSpec
from quadload_drake.world import World, as_scenario

__all__ = ["graphs", "graph_files", "normalized"]


def _window_flight(world):
    """The window flight's diagram, flying the paper's plan (its structure does not depend on
    it)."""
    plan = plan_swing(PAPER_LOES, SwingSpec(), verify=False)
    return build_window_flight(world, plan, PAPER_LOES, z_cruise=as_scenario(world).lab.hover.z)


def _builders():
    return {"identification_flight": build_identification_flight, "window_flight": _window_flight}


def normalized(graphviz):
    """Graphviz text that does not depend on the process: Drake's global system ids renumbered
    from 1 in order of appearance, and the edges (listed in hash order) sorted."""
    ids = {}
    text = re.sub(
        r"(digraph _|cluster|\bs)(\d+)",
        lambda m: m.group(1) + ids.setdefault(m.group(2), str(len(ids) + 1)),
        graphviz,
    )
    lines = text.splitlines()
    edges = [i for i, line in enumerate(lines) if " -> " in line]
    for i, line in zip(edges, sorted(lines[i] for i in edges)):
        lines[i] = line
    return "\n".join(lines) + "\n"


def graphs(world=None, max_depth=1):
    """{name: dot text} for every diagram builder, on ``world`` (a world or a scenario; default
    hummingbird)."""
    world = World() if world is None else world
    return {
        name: normalized(build(world)[0].GetGraphvizString(max_depth=max_depth))
        for name, build in _builders().items()
    }


def graph_files(out, world=None):
    """{path: content} of every graph (on ``world``) in folder ``out``: .dot, and .svg where
    graphviz's ``dot`` exists."""
    dot = shutil.which("dot")
    files = {}
    for name, text in graphs(world).items():
        files[out / f"{name}.dot"] = text
        if dot:
            files[out / f"{name}.svg"] = subprocess.run(
                [dot, "-Tsvg"], input=text.encode(), capture_output=True, check=True
            ).stdout
    return files
