"""``quadload-drake world``: print a world as YAML, the starting point of a lab's own file."""

from quadload_drake.world import load_world, world_to_yaml


def add_arguments(parser):
    parser.add_argument("--world", default="hummingbird", help="world YAML file (default: hummingbird)")


def run(args):
    print(world_to_yaml(load_world(args.world)), end="")
    return 0
