"""``quadload-drake plan``: plan the swing-up on a LOES (paper §III, Eq 21–29) and export it.

With ``--mission DIR`` it runs the mission's planning step on the lab's beliefs instead (x_F and
the altitude from the window, the verdict with its rehearsal, the dive, the stop) and writes the
mission a lab takes to its vehicle (``mission_file.py``); a refusal (exit 3) writes only its
``mission.json``.
"""

import dataclasses
import sys
from pathlib import Path

from quadload_drake.common.config import read_yaml
from quadload_drake.common.errors import EXIT_OK, EXIT_REFUSED, InputError
from quadload_drake.common.outputs import (
    check_apart,
    check_file,
    check_folder,
    check_png,
    json_text,
    write_all,
)
from quadload_drake.common.progress import stage_printer
from quadload_drake.identification.loes import PAPER_LOES
from quadload_drake.mission.beliefs import read_loes
from quadload_drake.mission.mission_file import MISSION_NAME
from quadload_drake.mission.planning_step import plan_mission, planner_text
from quadload_drake.planning.collocation import MODELS, plan_swing
from quadload_drake.planning.spec import SwingSpec, load_spec
from quadload_drake.report.figures import figure_png, swing_figure
from quadload_drake.report.mission_folder import mission_files
from quadload_drake.world import load_scenario

__all__ = ["add_arguments", "run"]


def _floats(text, count, option):
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != count:
        raise InputError(f"{option} needs {count} comma-separated numbers, got '{text}'")
    return values


def add_arguments(parser):
    source = parser.add_mutually_exclusive_group()
    source.add_argument(
        "--preset",
        choices=["paper"],
        help="the paper's LOES (Eq 24) and problem (Eq 25-29); the default",
    )
    source.add_argument(
        "--spec",
        metavar="FILE",
        help="YAML spec: optional 'loes:' (K, wn, zeta, b1) and 'swing:' sections",
    )
    source.add_argument(
        "--loes",
        metavar="LOES",
        help="plan on this LOES (Eq 8): K,wn,zeta or the JSON file identify --json wrote",
    )
    parser.add_argument("--y0", type=float, help="start hover position y_Q(0) in m (Eq 25)")
    tf = parser.add_mutually_exclusive_group()
    tf.add_argument("--tf", type=float, help="fixed final time t_F in s (Eq 29)")
    tf.add_argument(
        "--tf-range",
        metavar="A,B",
        help="free final time in [A, B] s, priced by the spec's time_cost",
    )
    parser.add_argument(
        "--model",
        choices=MODELS,
        help="plan on the LOES (Eq 9, a convex QP; the default) or the pendulum "
        "(Eq 7, by sequential convex programming)",
    )
    parser.add_argument(
        "--solver",
        help="clarabel, osqp (default: on the LOES the QP's closed form where it settles, else "
        "clarabel; on the pendulum the condensed SCP, else clarabel); snopt, ipopt, nlopt "
        "solve the same transcription as an NLP, as a check",
    )
    parser.add_argument(
        "--json", metavar="OUT", help="write the plan's numbers as JSON ('-': stdout)"
    )
    parser.add_argument(
        "--csv", metavar="OUT", help="write 50 Hz setpoints t,y_r,yd_r,ydd_r,y_e_pred"
    )
    parser.add_argument("--plot", metavar="FIG.png", help="draw the plan (Fig 7's four panels)")
    parser.add_argument(
        "--world",
        help="world YAML file: plan with its (lab's) cable length for "
        "Eq 7 (default: the spec's, the paper problem's 1 m); "
        "with --mission the lab's world (default: hummingbird)",
    )
    parser.add_argument(
        "--mission",
        metavar="DIR",
        type=Path,
        help="plan the mission on the lab's world and write it into DIR (new or "
        "empty): mission.json, setpoints.csv, plan.png; with --loes or "
        "--spec (its loes: only), --world and --quiet alone",
    )
    parser.add_argument("--quiet", action="store_true", help="no stage lines on stderr (--mission)")


# the options of a swing-up's own problem and outputs, none of which a mission takes
PROBLEM_OPTIONS = ("preset", "y0", "tf", "tf_range", "model", "solver", "json", "csv", "plot")


def _problem(args):
    if args.spec:
        loes, spec = load_spec(args.spec)
    elif args.loes:
        loes, spec = read_loes(args.loes)[0], SwingSpec()
    else:
        loes, spec = PAPER_LOES, SwingSpec()
    if args.world:
        spec = dataclasses.replace(spec, cable_length=load_scenario(args.world).lab.cable.length)
    if args.y0 is not None:
        spec = spec.with_y0(args.y0)
    if args.tf is not None:
        spec = spec.with_tf(args.tf)
    if args.tf_range:
        spec = spec.with_tf(*_floats(args.tf_range, 2, "--tf-range"))
    return loes, spec


def run(args) -> int:
    if args.mission is not None:
        return run_mission_plan(args)
    if args.quiet:
        raise InputError("--quiet applies to --mission (plan prints one line otherwise)")
    check_file(args.json, "--json")
    check_file(args.csv, "--csv")
    check_png(args.plot, "--plot")
    check_apart(
        {"--json": args.json, "--csv": args.csv, "--plot": args.plot},
        {"the spec file": args.spec, "the world file": args.world},
    )
    loes, spec = _problem(args)
    plan = plan_swing(loes, spec, model=args.model or "loes", solver=args.solver)
    summary = plan.summary()
    text = json_text(summary)
    png = None
    if args.plot:
        png = figure_png(swing_figure([(plan, {"color": "tab:green"})]))
    files = {}
    if args.json:
        files[args.json] = text
    if args.csv:
        files[args.csv] = plan.setpoints_csv()
    if png is not None:
        files[args.plot] = png
    write_all(files)
    if not plan.converged:
        print(f"warning: the plan did not converge: {plan.status}", file=sys.stderr)
    print(
        f"plan: {plan.model} y0={spec.x0[0]:g} m tF={plan.tf:.3f} s cost={plan.cost:.6g} "
        f"m²/s³ solver={plan.solver} {plan.method} ({plan.status}) "
        f"solve={plan.solve_time_s * 1e3:.2f} ms "
        f"terminal_error={summary['terminal_error']:.2e} "
        f"max_bound_violation={plan.max_bound_violation:.2e}"
    )
    return 0


def _mission_loes(args):
    """(LOES, evidence, where it came from) of ``--loes`` or a spec file's ``loes:``."""
    if args.loes:
        return (*read_loes(args.loes), args.loes)
    if not args.spec:
        raise InputError(
            "--mission needs the identified LOES: give --loes K,wn,zeta (or the JSON "
            "file identify --json wrote) or --spec FILE with a loes: section"
        )
    loes, _ = load_spec(args.spec)
    data = read_yaml(Path(args.spec).read_text()) or {}
    if "swing" in data:
        raise InputError(
            f"--spec {args.spec}: a swing: section does not apply to --mission (the "
            "mission chooses its swing-up from the window); give its loes: alone"
        )
    if "loes" not in data:
        raise InputError(
            f"--spec {args.spec}: no loes: section, and --mission needs the identified LOES"
        )
    return loes, None, args.spec


def run_mission_plan(args) -> int:
    """``plan --mission DIR``: the mission planned and judged on the lab's world, written."""
    given = [name for name in PROBLEM_OPTIONS if getattr(args, name) is not None]
    if given:
        raise InputError(
            f"--{given[0].replace('_', '-')} does not combine with --mission (the "
            "mission chooses its own swing-up; only --world and --quiet combine)"
        )
    folder = check_folder(args.mission, "--mission")
    say = stage_printer(args.quiet)
    lab = load_scenario(args.world).lab
    loes, evidence, source = _mission_loes(args)
    say(
        f"planning the mission on K = {loes.K:.4g}, wn = {loes.wn:.4g} rad/s, "
        f"zeta = {loes.zeta:.4g}: x_F from the window, the verdict with its rehearsal ..."
    )
    mission_plan = plan_mission(lab, loes, evidence=evidence)
    write_all(mission_files(folder, lab, loes, mission_plan, evidence=evidence, source=str(source)))
    if mission_plan.refused:
        print(f"REFUSED before take-off: {mission_plan.refusal}", file=sys.stderr)
        print(f"wrote {folder / MISSION_NAME} (refused)")
        return EXIT_REFUSED
    plan = mission_plan.plan
    print(
        f"mission: x_F = ({', '.join(f'{v:.2f}' for v in mission_plan.spec.xf)}), t_F "
        f"{plan.tf:g} s, cruise z = {mission_plan.z_cruise:.3f} m, dive "
        f"{mission_plan.dive_m:g} m{' after a slack phase' if mission_plan.slack else ''}, "
        f"tracker '{lab.mission.tracker}', {planner_text(plan)}; rehearsed least clearance "
        f"{mission_plan.rehearsal.least_clearance_m * 100:.1f} cm: GO"
    )
    print(f"wrote {folder}/{{{MISSION_NAME},setpoints.csv,plan.png}}")
    return EXIT_OK
