"""``quadload-drake demo``: the mission end to end, written into a fresh output folder.

Identification flight → identify → plan (from the identified LOES) → the three-stage window
flight with every tracker, and the paper's own experiment → report. Exit status 0 when the
default tracker passed, 1 when it flew and failed, 2 for bad input, 3 when the pass was refused
before take-off (the verdict, ``quadload_drake.mission.verdict``). stdout has one line per flight,
terminal or not.
"""

import time
from pathlib import Path

from quadload_drake.common.errors import EXIT_FAILED, EXIT_OK, EXIT_REFUSED
from quadload_drake.common.outputs import check_folder, reserve_folder
from quadload_drake.common.progress import stage_printer
from quadload_drake.mission.judging import outcome_line
from quadload_drake.mission.run import run_mission
from quadload_drake.report.mission_report import write_mission_outputs
from quadload_drake.world import TRACKERS, load_scenario


def add_arguments(parser):
    parser.add_argument(
        "--world", default="hummingbird", help="world YAML file (default: hummingbird)"
    )
    parser.add_argument(
        "--out", type=Path, help="output folder (default: out/<timestamp>/; never overwritten)"
    )
    parser.add_argument("--quiet", action="store_true", help="no stage lines on stderr")


def run(args):
    scenario = load_scenario(args.world)
    if args.out is not None:
        out = check_folder(args.out, "--out")
    else:  # a fresh folder, reserved now: two demos started in the same second get two
        out = reserve_folder(Path("out") / time.strftime("%Y%m%d-%H%M%S"), "out")
    try:
        result = run_mission(
            scenario, trackers=TRACKERS, progress=stage_printer(args.quiet), paper_baseline=True
        )
        written = write_mission_outputs(result, out)
    except BaseException:
        if args.out is None and not any(out.iterdir()):
            out.rmdir()  # the folder it reserved, and nothing was written: leave none behind
        raise
    print(f"wrote {len(written)} files into {out}/")
    if not result.mission_plan.refused:
        for name, flown in result.outcomes.items():
            print(f"  {name}: {outcome_line(flown)}")
    outcome = result.default
    print(
        f"tracker '{scenario.lab.mission.tracker}': {outcome_line(outcome)} "
        f"({result.timings['total_s']:.1f} s)"
    )
    if outcome.refused:
        return EXIT_REFUSED
    return EXIT_OK if outcome.passed else EXIT_FAILED
