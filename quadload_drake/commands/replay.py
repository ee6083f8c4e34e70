"""``quadload-drake replay LOG --mission FILE --csv OUT``: a recorded log fed through the desktop
controller frame by frame, the dry run a lab does before it arms the vehicle.

LOG is read as ``identify`` reads it (a CSV log, a Motive export or a ROS bag, with the same
options, but as measured: no repair), each frame going to ``DesktopController.step`` at its time
from the first complete frame, as a live loop would: a frame with a NaN (empty) cell goes as None
and a dropped row is a tick skipped, so the estimator predicts through any gap (``--max-gap``
does not apply). OUT
has one row per frame: ``t`` (s, from the first frame), ``F_des`` (N), ``phi_des`` (rad),
``stage`` and ``abort`` (the abort's reason, 0: none; ``systems/mode_switcher.py``). Exit 0
once written, whatever the stages; a refused mission is exit 3, nothing written.
"""

import sys

import numpy as np

from quadload_drake.commands.identify import add_log_arguments, read_any
from quadload_drake.common.errors import EXIT_OK, EXIT_REFUSED, InputError, Refusal
from quadload_drake.common.outputs import check_apart, check_file, write_all
from quadload_drake.common.tables import table_csv
from quadload_drake.desktop import DesktopController
from quadload_drake.world import TRACKERS

__all__ = ["add_arguments", "run", "replay"]


def add_arguments(parser):
    parser.add_argument(
        "--mission",
        required=True,
        metavar="FILE",
        help="the mission.json that `plan --mission` wrote",
    )
    parser.add_argument(
        "--tracker",
        choices=TRACKERS,
        help="fly the mission's plan with this tracker (default: the mission's)",
    )
    parser.add_argument(
        "--csv",
        required=True,
        metavar="OUT",
        help="the commands, one row per frame: t,F_des,phi_des,stage,abort",
    )
    add_log_arguments(parser, bridge=False)


def replay(controller, log):
    """The commands of ``controller`` for each frame of ``log`` (a ``FlightLog`` as measured)
    from its first complete one, as columns {t, F_des, phi_des, stage, abort}; a frame with a
    NaN goes to ``step`` as None."""
    frames = log.positions.T
    whole = np.all(np.isfinite(frames), axis=1)
    first = int(np.argmax(whole))
    t, frames, whole = log.t[first:] - log.t[first], frames[first:], whole[first:]
    rows = [controller.step(s, frame if ok else None) for s, frame, ok in zip(t, frames, whole)]
    return {
        "t": t,
        "F_des": np.array([r.F_des for r in rows]),
        "phi_des": np.array([r.phi_des for r in rows]),
        "stage": np.array([r.stage for r in rows]),
        "abort": np.array([r.abort for r in rows]),
    }


def run(args) -> int:
    check_file(args.csv, "--csv")
    check_apart({"--csv": args.csv}, {"the log": args.log, "the mission": args.mission})
    if args.max_gap is not None:
        raise InputError(
            "--max-gap does not apply to replay: a missing frame goes to the "
            "controller as None, as in a live loop, however long the gap"
        )
    log = read_any(args, repair=False)
    try:
        controller = DesktopController.from_mission(args.mission, args.tracker)
    except Refusal as refusal:
        print(
            f"quadload-drake replay: the mission was refused before take-off: {refusal}",
            file=sys.stderr,
        )
        return EXIT_REFUSED
    if log.source:
        print(log.source)
    columns = replay(controller, log)
    write_all({args.csv: table_csv(columns, integers=("stage", "abort"), rounded={"t": 9})})
    print(f"{log.n} frames over {columns['t'][-1]:.2f} s; at the end {controller.stage_line()}")
    print(f"wrote {args.csv}")
    return EXIT_OK
