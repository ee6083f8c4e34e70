"""``quadload-drake diagrams``: each builder's Drake graph as NAME.dot (and NAME.svg with
``dot``)."""

import shutil
from pathlib import Path

from quadload_drake.common.outputs import check_folder, write_all
from quadload_drake.report.diagrams import graph_files
from quadload_drake.world import load_scenario

__all__ = ["add_arguments", "run"]


def add_arguments(parser):
    parser.add_argument(
        "--world", default="hummingbird", help="world YAML file (default: hummingbird)"
    )
    parser.add_argument(
        "--out", type=Path, default=Path("diagrams"), help="output folder (default diagrams/)"
    )


def run(args):
    world = load_scenario(args.world)
    check_folder(args.out, "--out", empty=False)
    written = write_all(graph_files(args.out, world))
    print(f"{args.out}/: {', '.join(p.name for p in written)}")
    if not shutil.which("dot"):
        print("graphviz 'dot' not found: wrote .dot only")
    return 0
