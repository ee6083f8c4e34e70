"""``quadload-drake idflight``: fly hover → chirp (Eq 23) → hover and write the 100 Hz mocap log."""

import shutil
from pathlib import Path

from quadload_drake.common.errors import InputError
from quadload_drake.common.outputs import (
    check_apart,
    check_file,
    check_folder,
    json_text,
    write_all,
)
from quadload_drake.flights.identification_flight import fly_identification
from quadload_drake.identification import rosbag
from quadload_drake.identification.estimator import identify
from quadload_drake.identification.logs import log_csv
from quadload_drake.identification.mocap import motive_take
from quadload_drake.world import load_scenario


def add_arguments(parser):
    parser.add_argument(
        "--world", default="hummingbird", help="world YAML file (default: hummingbird)"
    )
    parser.add_argument(
        "--csv",
        required=True,
        type=Path,
        help="where to write the 100 Hz log t,y_Q,z_Q,y_P,z_P,y_r (y_r: the chirp reference)",
    )
    parser.add_argument(
        "--bag",
        type=Path,
        metavar="DIR",
        help="also write the log as a ROS 2 bag folder (PoseStamped on /quad/pose "
        "and /load/pose; needs the [ros] extra)",
    )
    parser.add_argument(
        "--motive",
        type=Path,
        metavar="FILE",
        help="also write the log as a Motive CSV export (rigid bodies quad and "
        "load, mm, Y up, the swing along X)",
    )
    parser.add_argument(
        "--identify", action="store_true", help="identify the LOES from the log too"
    )
    parser.add_argument(
        "--json", type=Path, help="write the flight (and identification) report here"
    )


def run(args):
    scenario = load_scenario(args.world)
    check_file(args.csv, "--csv")
    check_file(args.json, "--json")
    check_file(args.motive, "--motive")
    check_apart(
        {"--csv": args.csv, "--json": args.json, "--bag": args.bag, "--motive": args.motive},
        {"the world file": args.world},
    )
    if args.bag is not None:
        rosbag.require_rosbags()
        check_folder(args.bag, "--bag")
    world = scenario.lab  # the chirp and its band are the lab's flight plan
    print(
        f"identification flight: chirp A = {world.chirp.amplitude} m, f_max = {world.chirp.f_max} "
        f"Hz, "
        f"{world.chirp.duration} s ...",
        flush=True,
    )
    record = fly_identification(scenario)
    summary = record.summary()
    print(
        f"  flew {summary['duration_s']:.1f} s in {summary['wall_time_s']:.2f} s "
        f"({summary['real_time_factor']:.0f}x real time); peak swing "
        f"{summary['peak_swing_deg']:.1f} deg, "
        f"min tension {summary['min_tension_n']:.3f} N, slack samples {summary['slack_samples']}"
    )
    log = record.flight_log()
    report = {"flight": summary, "world": str(args.world)}
    if args.identify:
        estimate = identify(log, f_max=world.chirp.f_max)
        report["identification"] = estimate.summary()
        print(
            f"  identified: K = {estimate.K:.4f}, wn = {estimate.wn:.4f} rad/s, "
            f"zeta = {estimate.zeta:.4f}, fit {estimate.fit_percent:.1f} % ({estimate.method})"
        )
        for warning in estimate.warnings:
            print(f"  warning: {warning}")
    files = {args.csv: log_csv(log)}
    if args.json:
        files[args.json] = json_text(report)
    if args.motive:
        files[args.motive] = motive_take(log)
    if args.bag is not None:
        print(f"  wrote {rosbag.write_bag(args.bag, log)}")
    try:
        written = write_all(files)
    except InputError:
        if args.bag is not None:
            shutil.rmtree(args.bag, ignore_errors=True)
        raise
    for path in written:
        print(f"  wrote {path}")
    return 0
