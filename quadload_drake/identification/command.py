"""``quadload-drake identify LOG.csv``: the LOES from a flight log (paper §II-C, Eq 8–17)."""

import math

from quadload_drake.errors import InputError
from quadload_drake.identification.estimator import METHODS, NUMERATORS, identify
from quadload_drake.identification.logs import COLUMNS, parse_columns, read_log
from quadload_drake.outputs import check_file, check_png, json_text, write_all

__all__ = ["add_arguments", "run"]


def add_arguments(parser):
    parser.add_argument("log", metavar="LOG.csv",
                        help=f"flight log with a header naming {','.join(COLUMNS)} (s, m)")
    parser.add_argument("--f-max", type=float, metavar="HZ",
                        help="top of the identification band, Hz (default: the world's chirp "
                             "band, chirp.f_max; 0.7 Hz for hummingbird)")
    parser.add_argument("--world", default="hummingbird",
                        help="world YAML file whose chirp the log flew (default: hummingbird)")
    parser.add_argument("--columns", default="", metavar="t=...,y_Q=...",
                        help="map our column names to the file's headers, e.g. y_Q=quad_y,y_P=load_y")
    parser.add_argument("--numerator", choices=NUMERATORS, default="k",
                        help="k: K alone (Eq 8, default); zero: b1·s + K")
    parser.add_argument("--method", choices=METHODS, default="transient",
                        help="transient: bias-free with the transient term (default); paper: plain Eq 16–17")
    parser.add_argument("--json", metavar="OUT", help="write the result as JSON")
    parser.add_argument("--plot", metavar="FIG.png", help="draw the paper's Fig 3 from the log")


def run(args) -> int:
    if args.f_max is None:
        from quadload_drake.world import load_scenario
        args.f_max = load_scenario(args.world).lab.chirp.f_max
    if not math.isfinite(args.f_max):
        raise InputError(f"f_max must be a finite number of Hz, got {args.f_max}")
    check_file(args.json, "--json")
    check_png(args.plot, "--plot")
    log = read_log(args.log, parse_columns(args.columns))
    estimate = identify(log, f_max=args.f_max, numerator=args.numerator, method=args.method)
    figure = None
    if args.plot:
        from quadload_drake.identification.figure import identification_figure_png
        figure = identification_figure_png(log, estimate)
    e = estimate
    zero = f"   b1 = {e.b1:.5g} s" if e.numerator == "zero" else ""
    print(f"K = {e.K:.5g}   ω_n = {e.wn:.5g} rad/s ({e.wn / (2 * math.pi):.4g} Hz)   "
          f"ζ = {e.zeta:.4g}{zero}")
    print(f"fit {e.fit_percent:.1f} %   band {e.band_hz[0]:.3g}–{e.band_hz[1]:.3g} Hz   "
          f"N = {e.N} of {e.n_samples} samples at {e.rate_hz:.5g} Hz   "
          f"cond {e.condition_number_scaled:.3g}   method {e.method}")
    for warning in e.warnings:
        print(f"warning: {warning}")
    files = {}
    if figure is not None:
        files[args.plot] = figure
    if args.json:
        summary = dict(e.summary(), log=str(args.log))
        files[args.json] = json_text(summary)
    write_all(files)
    return 0
