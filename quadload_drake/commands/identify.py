"""``quadload-drake identify LOG``: the LOES from a flight log (paper §II-C, Eq 8–17).

LOG is a CSV log, a Motive CSV export (``mocap.py``) or a ROS bag (``rosbag.py``): each is read,
then repaired and checked by one pipeline (``logs.py``).
"""

import math
import sys

from quadload_drake.common.errors import InputError
from quadload_drake.common.outputs import check_apart, check_file, check_png, json_text, write_all
from quadload_drake.identification import mocap, rosbag
from quadload_drake.identification.estimator import METHODS, NUMERATORS, identify
from quadload_drake.identification.loes import positive_gain
from quadload_drake.identification.logs import (
    COLUMNS,
    LENGTH_UNITS,
    MAX_GAP_S,
    TIME_UNITS,
    parse_columns,
    read_log,
)
from quadload_drake.mission.beliefs import evidence_of
from quadload_drake.report.figures import figure_png, identification_figure
from quadload_drake.world import load_scenario

__all__ = ["add_arguments", "add_log_arguments", "read_any", "run"]

SINGULAR = 1.0 / sys.float_info.epsilon  # cond of the scaled regression: beyond it, no digit holds


LOG_HELP = (
    f"a CSV log with a header naming {','.join(COLUMNS)}, a Motive CSV export, or a ROS "
    "bag (a ROS 1 .bag, a ROS 2 bag folder)"
)


def add_arguments(parser):
    parser.add_argument(
        "--f-max",
        type=float,
        metavar="HZ",
        help="top of the identification band, Hz (default: the world's chirp "
        "band, chirp.f_max; 0.7 Hz for hummingbird)",
    )
    parser.add_argument(
        "--world",
        default="hummingbird",
        help="world YAML file whose chirp the log flew (default: hummingbird)",
    )
    add_log_arguments(parser)
    parser.add_argument(
        "--numerator",
        choices=NUMERATORS,
        default="k",
        help="k: K alone (Eq 8, default); zero: b1·s + K",
    )
    parser.add_argument(
        "--method",
        choices=METHODS,
        default="transient",
        help="transient: bias-free with the transient term (default); paper: plain Eq 16–17",
    )
    parser.add_argument("--json", metavar="OUT", help="write the result as JSON")
    parser.add_argument("--plot", metavar="FIG.png", help="draw the paper's Fig 3 from the log")


def add_log_arguments(parser, bridge=True):
    """LOG and the options that read it (``read_any``): columns, units, gaps, topics, bodies,
    axis. ``bridge=False``: the log is read as measured, ``--max-gap`` (default None) bad input."""
    parser.add_argument("log", metavar="LOG", help=LOG_HELP)
    parser.add_argument(
        "--columns",
        default="",
        metavar="t=...,y_Q=...",
        help="map our column names to the file's headers, e.g. y_Q=quad_y,y_P=load_y",
    )
    parser.add_argument(
        "--time-unit", choices=TIME_UNITS, default="s", help="the CSV log's t (default s)"
    )
    parser.add_argument(
        "--length-unit",
        choices=LENGTH_UNITS,
        default=None,
        help="the CSV log's positions (default m; a Motive export's header says)",
    )
    parser.add_argument(
        "--max-gap",
        type=float,
        default=MAX_GAP_S if bridge else None,
        metavar="S",
        help=f"bridge occlusions and dropped frames up to S seconds between "
        f"measured samples (default {MAX_GAP_S:g}); refuse longer ones"
        if bridge
        else "does not apply: a lost frame goes to the controller as None, however long the gap",
    )
    parser.add_argument("--quad-topic", metavar="TOPIC", help="ROS bag: the quad's pose topic")
    parser.add_argument("--load-topic", metavar="TOPIC", help="ROS bag: the load's pose topic")
    parser.add_argument(
        "--quad-body", metavar="NAME", help="Motive export: the quad's rigid body (or marker) name"
    )
    parser.add_argument(
        "--load-body", metavar="NAME", help="Motive export: the load's rigid body (or marker) name"
    )
    parser.add_argument(
        "--axis",
        choices=("x", "y", "z"),
        help="ROS bag or Motive export: the horizontal axis of the swing "
        "(default: the principal direction of the load's motion relative "
        "to the quad)",
    )


def run(args) -> int:
    lab = load_scenario(args.world).lab
    if args.f_max is None:
        args.f_max = lab.chirp.f_max
    if not math.isfinite(args.f_max):
        raise InputError(f"f_max must be a finite number of Hz, got {args.f_max}")
    check_file(args.json, "--json")
    check_png(args.plot, "--plot")
    check_apart(
        {"--json": args.json, "--plot": args.plot},
        {"the log": args.log, "the world file": args.world},
    )
    log = read_any(args)
    estimate = identify(log, f_max=args.f_max, numerator=args.numerator, method=args.method)
    _determined(estimate, args.log)
    figure = None
    if args.plot:
        figure = figure_png(identification_figure(log, estimate))
    e = estimate
    if log.source:
        print(log.source)
    zero = f"   b1 = {e.b1:.5g} s" if e.numerator == "zero" else ""
    print(
        f"K = {e.K:.5g}   ω_n = {e.wn:.5g} rad/s ({e.wn / (2 * math.pi):.4g} Hz)   "
        f"ζ = {e.zeta:.4g}{zero}"
    )
    print(
        f"fit {e.fit_percent:.1f} %   band {e.band_hz[0]:.3g}–{e.band_hz[1]:.3g} Hz   "
        f"N = {e.N} of {e.n_samples} samples at {e.rate_hz:.5g} Hz   "
        f"cond {e.condition_number_scaled:.3g}   method {e.method}"
    )
    for warning in e.warnings:
        print(f"warning: {warning}")
    files = {}
    if figure is not None:
        files[args.plot] = figure
    if args.json:
        summary = dict(
            e.summary(),
            **evidence_of(e, log, lab).summary(),
            log=str(args.log),
            source=log.source or None,
        )
        files[args.json] = json_text(summary)
    write_all(files)
    return 0


def _determined(estimate, log):
    """Bad input if the log does not determine the LOES: a singular regression (no excitation)
    or numbers that are not finite (no swing). A determined but doubtful estimate (a tiny swing,
    ζ < 0, a poor fit) is answered, with its warnings. K > 0 is no load hanging under the quad
    (swapped bodies): bad input."""
    low, high = estimate.band_hz
    nothing = (
        f"{log}: no damped pendulum in the band {low:.3g}–{high:.3g} Hz (does the quad "
        "move, and the load swing?)"
    )
    if not estimate.condition_number_scaled < SINGULAR:
        raise InputError(
            f"{nothing}: the regression is singular (cond "
            f"{estimate.condition_number_scaled:.2g}); the log does not determine K"
        )
    if not all(math.isfinite(v) for v in (estimate.K, estimate.wn, estimate.zeta)):
        raise InputError(
            f"{nothing}: K = {estimate.K:.3g}, ω_n = {estimate.wn:.3g} rad/s, "
            f"ζ = {estimate.zeta:.3g}"
        )
    if estimate.K > 0:
        raise InputError(f"{log}: {positive_gain(estimate.K, estimate.wn)}")


def read_any(args, repair=True):
    """The log at ``args.log`` by its kind; an option of another kind's is bad input.
    ``repair=False``: its samples as measured (``FlightLog.from_arrays``)."""
    kind = "bag" if rosbag.is_bag(args.log) else "motive" if mocap.is_motive(args.log) else "csv"
    own = {
        "bag": ("quad_topic", "load_topic", "axis"),
        "motive": ("quad_body", "load_body", "axis"),
        "csv": ("columns",),
    }[kind]
    for option in ("quad_topic", "load_topic", "quad_body", "load_body", "axis", "columns"):
        if getattr(args, option) and option not in own:
            raise InputError(
                f"--{option.replace('_', '-')} does not apply to "
                f"{ {'bag': 'a ROS bag', 'motive': 'a Motive export', 'csv': 'a CSV log'}[kind] }"
            )
    if kind != "csv" and args.time_unit != "s":
        raise InputError(
            "--time-unit applies to a CSV log (a bag's stamps and a Motive export's "
            "time are in seconds)"
        )
    every_reader = {"max_gap_s": args.max_gap, "repair": repair}
    if kind == "bag":
        if args.length_unit not in (None, "m"):
            raise InputError(
                "--length-unit applies to a CSV log or a Motive export (a ROS bag is in m)"
            )
        return rosbag.read_bag(
            args.log, args.quad_topic, args.load_topic, axis=args.axis, **every_reader
        )
    if kind == "motive":
        return mocap.read_motive(
            args.log,
            args.quad_body,
            args.load_body,
            axis=args.axis,
            length_unit=args.length_unit,
            **every_reader,
        )
    return read_log(
        args.log,
        parse_columns(args.columns),
        time_unit=args.time_unit,
        length_unit=args.length_unit or "m",
        **every_reader,
    )
