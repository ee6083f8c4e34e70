"""``quadload-drake figures``: the paper's figures, one flag each (``FIGURES``; add more there)."""

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from quadload_drake.errors import InputError  # noqa: E402
from quadload_drake.outputs import check_folder, write_all  # noqa: E402

__all__ = ["add_arguments", "run", "swing_figure", "figure_png", "fig7", "fig8", "FIGURES"]

Y0_COLOURS = {1.0: "red", 0.0: "green", -1.0: "blue"}       # Fig 7 caption
TF_STYLES = {3.0: "dotted", 5.0: "dashed", 7.0: "solid"}     # Fig 7 caption


def swing_figure(plans_and_styles, hover_z=1.5):
    """Fig 7's four panels for (plan, matplotlib line style) pairs: (a) the load path in the
    y–z plane (y_P = y_Q + y_e, z_P = z_Q − √(L² − y_e²), Eq 1, the quad at ``hover_z``),
    (b) y_Q, (c) ẏ_Q, (d) ÿ_Q."""
    fig, axes = plt.subplots(2, 2, figsize=(10, 7))
    for plan, style in plans_and_styles:
        t = np.linspace(0.0, plan.tf, 701)
        y, yd, ydd = plan.reference(t)
        y_e = plan.y_e_pred(t)
        L = plan.pendulum_length
        axes[0, 0].plot(y + y_e, hover_z - np.sqrt(np.maximum(L**2 - y_e**2, 0.0)), **style)
        for ax, v in zip((axes[0, 1], axes[1, 0], axes[1, 1]), (y, yd, ydd)):
            ax.plot(t, v, **style)
    labels = [("(a) load path", "y_P (m)", "z_P (m)"), ("(b) quadrotor position", "t (s)",
              "y_Q (m)"), ("(c) quadrotor velocity", "t (s)", "ẏ_Q (m/s)"),
              ("(d) quadrotor acceleration", "t (s)", "ÿ_Q (m/s²)")]
    for ax, (title, xlabel, ylabel) in zip(axes.ravel(), labels):
        ax.set(title=title, xlabel=xlabel, ylabel=ylabel)
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig


def figure_png(fig) -> bytes:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=120)
    plt.close(fig)
    return buffer.getvalue()


def fig7(scenario):
    """Fig 7: the nine (y_0, t_F) swing-ups of Eq 25–29 planned on the paper's LOES (Eq 24),
    the load's path drawn below the world's hover altitude."""
    from quadload_drake.loes import PAPER_LOES
    from quadload_drake.planning.collocation import plan_swing
    from quadload_drake.planning.spec import paper_cases
    pairs = []
    for (y0, tf), spec in paper_cases():
        plan = plan_swing(PAPER_LOES, spec, verify=False)
        pairs.append((plan, {"color": Y0_COLOURS[y0], "linestyle": TF_STYLES[tf],
                             "label": f"y0={y0:g} m, tF={tf:g} s"}))
    fig = swing_figure(pairs, scenario.lab.hover.z)
    fig.legend(*fig.axes[1].get_legend_handles_labels(), loc="lower center", ncol=5, fontsize=7)
    fig.tight_layout(rect=(0.0, 0.07, 1.0, 1.0))  # the legend below the panels, hiding no curve
    return fig


def fig8(scenario):
    """Fig 8: desired vs flown y_Q, ẏ_Q, ÿ_Q, y_e of the world's mission (identify → plan →
    fly with its default tracker, ~10 s). A refused pass has no Fig 8: InputError."""
    from quadload_drake.mission import run_mission
    from quadload_drake.report import fig8_figure
    result = run_mission(scenario)
    if not result.flights:
        raise InputError(f"no Fig 8: the pass was refused before take-off ({result.mission_plan.refusal})")
    return fig8_figure(result, result.lab.mission.tracker)


FIGURES = {"fig7": ("Fig 7: nine planned swing-ups, load path, y_Q, ẏ_Q, ÿ_Q", fig7),
           "fig8": ("Fig 8: the mission's desired vs flown y_Q, ẏ_Q, ÿ_Q, y_e", fig8)}


def add_arguments(parser):
    parser.add_argument("--world", default="hummingbird", help="world YAML file (default: hummingbird)")
    for name, (help_text, _) in FIGURES.items():
        parser.add_argument(f"--{name}", action="store_true", help=help_text)
    parser.add_argument("--out", default="figures", metavar="DIR",
                        help="directory for the PNG files (default: figures)")


def run(args) -> int:
    chosen = [name for name in FIGURES if getattr(args, name)]
    if not chosen:
        raise InputError("choose a figure: " + ", ".join(f"--{n}" for n in FIGURES))
    from quadload_drake.world import load_scenario
    scenario = load_scenario(args.world)
    out = check_folder(args.out, "--out", empty=False)
    pngs = {out / f"{name}.png": figure_png(FIGURES[name][1](scenario)) for name in chosen}
    for path in write_all(pngs):
        print(f"figures: wrote {path}")
    return 0
