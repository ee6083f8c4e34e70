"""``quadload-drake world``: print a world as YAML, the starting point of a lab's own file.

The truth first (what is simulated), then a ``lab:`` mapping of what the lab believes
differently (absent when the lab knows the world exactly); the output loads back as it was.
"""

from quadload_drake.world import load_scenario, scenario_to_yaml


def add_arguments(parser):
    parser.add_argument(
        "--world", default="hummingbird", help="world YAML file (default: hummingbird)"
    )


def run(args):
    print(scenario_to_yaml(load_scenario(args.world)), end="")
    return 0
