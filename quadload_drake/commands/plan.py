"""``quadload-drake plan``: plan the swing-up on a LOES (paper §III, Eq 21–29) and export it."""

import dataclasses
import sys

from quadload_drake.errors import InputError
from quadload_drake.loes import PAPER_LOES, Loes
from quadload_drake.outputs import check_apart, check_file, check_png, json_text, write_all
from quadload_drake.planning.collocation import MODELS, plan_swing
from quadload_drake.planning.spec import SwingSpec, load_spec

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
    source.add_argument("--preset", choices=["paper"],
                        help="the paper's LOES (Eq 24) and problem (Eq 25-29); the default")
    source.add_argument("--spec", metavar="FILE",
                        help="YAML spec: optional 'loes:' (K, wn, zeta, b1) and 'swing:' sections")
    source.add_argument("--loes", metavar="K,wn,zeta",
                        help="plan the paper's problem on this LOES (Eq 8)")
    parser.add_argument("--y0", type=float, help="start hover position y_Q(0) in m (Eq 25)")
    tf = parser.add_mutually_exclusive_group()
    tf.add_argument("--tf", type=float, help="fixed final time t_F in s (Eq 29)")
    tf.add_argument("--tf-range", metavar="A,B",
                    help="free final time in [A, B] s, priced by the spec's time_cost")
    parser.add_argument("--model", choices=MODELS, default="loes",
                        help="plan on the LOES (Eq 9, a convex QP) or the pendulum (Eq 7, by "
                             "sequential convex programming)")
    parser.add_argument("--solver", help="clarabel (the default), osqp; snopt, ipopt, nlopt "
                                         "solve the same transcription as an NLP, as a check")
    parser.add_argument("--json", metavar="OUT", help="write the plan's numbers as JSON ('-': stdout)")
    parser.add_argument("--csv", metavar="OUT", help="write 50 Hz setpoints t,y_r,yd_r,ydd_r,y_e_pred")
    parser.add_argument("--plot", metavar="FIG.png", help="draw the plan (Fig 7's four panels)")
    parser.add_argument("--world", help="world YAML file: plan with its (lab's) cable length for "
                                        "Eq 7 (default: the spec's, the paper problem's 1 m)")


def _problem(args):
    if args.spec:
        loes, spec = load_spec(args.spec)
    elif args.loes:
        loes, spec = Loes.parse(args.loes), SwingSpec()
    else:
        loes, spec = PAPER_LOES, SwingSpec()
    if args.world:
        from quadload_drake.world import load_scenario
        spec = dataclasses.replace(spec, cable_length=load_scenario(args.world).lab.cable.length)
    if args.y0 is not None:
        spec = spec.with_y0(args.y0)
    if args.tf is not None:
        spec = spec.with_tf(args.tf)
    if args.tf_range:
        spec = spec.with_tf(*_floats(args.tf_range, 2, "--tf-range"))
    return loes, spec


def run(args) -> int:
    check_file(args.json, "--json")
    check_file(args.csv, "--csv")
    check_png(args.plot, "--plot")
    check_apart({"--json": args.json, "--csv": args.csv,
                 "--plot": args.plot}, {"the spec file": args.spec, "the world file": args.world})
    loes, spec = _problem(args)
    plan = plan_swing(loes, spec, model=args.model, solver=args.solver)
    summary = plan.summary()
    text = json_text(summary)
    png = None
    if args.plot:
        from quadload_drake.figures import figure_png, swing_figure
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
    print(f"plan: {plan.model} y0={spec.x0[0]:g} m tF={plan.tf:.3f} s cost={plan.cost:.6g} "
          f"m²/s³ solver={plan.solver} {plan.method} ({plan.status}) "
          f"solve={plan.solve_time_s * 1e3:.2f} ms "
          f"terminal_error={summary['terminal_error']:.2e} "
          f"max_bound_violation={plan.max_bound_violation:.2e}")
    return 0
