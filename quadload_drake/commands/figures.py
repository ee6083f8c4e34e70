"""``quadload-drake figures``: the paper's figures, one flag each (``FIGURES``; add more there);
with no flag, all of them."""

from quadload_drake.common.errors import InputError
from quadload_drake.common.outputs import check_folder, write_all
from quadload_drake.mission.run import run_mission
from quadload_drake.report.figures import fig7_figure, fig8_figure, figure_png
from quadload_drake.world import load_scenario

__all__ = ["add_arguments", "run", "FIGURES"]


def _fig7(scenario):
    return fig7_figure(scenario.lab.hover.z)


def _fig8(scenario):
    """Fig 8 of the world's mission (identify → plan → fly with its default tracker). A refused
    pass has no Fig 8: InputError.
    """
    result = run_mission(scenario)
    if not result.flights:
        raise InputError(
            f"no Fig 8: the pass was refused before take-off ({result.mission_plan.refusal})"
        )
    return fig8_figure(result, result.lab.mission.tracker)


FIGURES = {
    "fig7": ("Fig 7: nine planned swing-ups, load path, y_Q, ẏ_Q, ÿ_Q", _fig7),
    "fig8": ("Fig 8: the mission's desired vs flown y_Q, ẏ_Q, ÿ_Q, y_e", _fig8),
}


def add_arguments(parser):
    parser.add_argument(
        "--world", default="hummingbird", help="world YAML file (default: hummingbird)"
    )
    for name, (help_text, _) in FIGURES.items():
        parser.add_argument(f"--{name}", action="store_true", help=f"{help_text} (no flag: all)")
    parser.add_argument(
        "--out",
        default="figures",
        metavar="DIR",
        help="directory for the PNG files (default: figures)",
    )


def run(args) -> int:
    chosen = [name for name in FIGURES if getattr(args, name)] or list(FIGURES)
    scenario = load_scenario(args.world)
    out = check_folder(args.out, "--out", empty=False)
    pngs = {out / f"{name}.png": figure_png(FIGURES[name][1](scenario)) for name in chosen}
    for path in write_all(pngs):
        print(f"figures: wrote {path}")
    return 0
