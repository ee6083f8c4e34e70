"""``quadload-drake sweep``: Monte Carlo robustness of the mission, the trackers side by side.

Trials run on a pool of processes (``--jobs``) or on Dask (``--dask local`` or a scheduler's
address; the ``[cluster]`` extra). With ``--out DIR`` each record is written to
``DIR/records.jsonl`` as it lands, and the report at the end; ``--resume DIR`` runs only the
trials that folder lacks (a finished folder is left as it is). Exit status 0 once every trial
has run (its failures are the sweep's findings), 2 bad input (nothing written), 130 interrupted
(the records so far kept).
"""

import json
import sys
from pathlib import Path

from quadload_drake.common.errors import InputError
from quadload_drake.common.outputs import (
    check_apart,
    check_file,
    check_folder,
    is_stdout,
    json_text,
    write_text_atomically,
)
from quadload_drake.common.progress import TrialBar
from quadload_drake.sweep.executors import executor_name, trial_executor
from quadload_drake.sweep.folder import RecordStream, SweepParameters, read, start
from quadload_drake.sweep.report import SUMMARY, summary_table, write_sweep_report
from quadload_drake.sweep.runner import PERTURBATIONS, missing_seeds, sweep, trial_seeds
from quadload_drake.world import TRACKERS, load_scenario

__all__ = ["add_arguments", "run"]

# Options that fix the sweep's records: a resumed sweep reads them from its folder.
FIXED_BY_THE_FOLDER = ("trials", "seed", "world", "trackers")


def add_arguments(parser):
    parser.add_argument("--trials", type=int, help="number of perturbed trials")
    parser.add_argument(
        "--seed", type=int, help="sweep seed; trial seeds derive from it (default 0)"
    )
    parser.add_argument(
        "--jobs",
        type=int,
        default=1,
        help="parallel processes, or Dask LocalCluster workers with --dask local (default 1)",
    )
    parser.add_argument("--world", help="base world YAML file (default: hummingbird)")
    parser.add_argument(
        "--trackers",
        help="comma-separated trackers to fly in each trial "
        "(default: all of paper, feedforward, tvlqr, replan)",
    )
    parser.add_argument(
        "--dask",
        metavar="ADDRESS",
        help="run the trials on Dask: 'local' starts a "
        "LocalCluster of --jobs worker processes, else a running scheduler's address "
        "(tcp://host:8786); needs the cluster extra",
    )
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="new folder: records.jsonl streamed as trials land, "
        "then summary.json, sweep.md and figures",
    )
    where.add_argument(
        "--resume",
        type=Path,
        metavar="DIR",
        help="finish the sweep in DIR (a folder "
        "of --out): run only its missing trials, with the parameters it holds",
    )
    parser.add_argument(
        "--json",
        type=Path,
        metavar="FILE",
        help="also (or instead) write the summary and records here",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def _trackers(text):
    trackers = TRACKERS if text is None else tuple(dict.fromkeys(text.split(",")))
    unknown = [repr(name) for name in trackers if name not in TRACKERS]
    if unknown:
        raise InputError(
            f"--trackers: unknown tracker {', '.join(unknown)} (choose from {', '.join(TRACKERS)})"
        )
    return trackers


def _new_sweep(args):
    """The parameters and base world of a sweep given on the command line."""
    if args.trials is None:
        raise InputError("--trials N is required (or --resume DIR)")
    if args.out is None and args.json is None:
        raise InputError("say where the records go: --out DIR, --json FILE or both")
    if args.trials < 1:
        raise InputError(f"--trials must be at least 1, got {args.trials}")
    seed = 0 if args.seed is None else args.seed
    if seed < 0:
        raise InputError(f"--seed must be non-negative, got {seed}")
    trackers = _trackers(args.trackers)
    world = args.world or "hummingbird"
    scenario = load_scenario(world)
    if scenario.lab != scenario.truth:
        raise InputError(
            f"sweep: the world file {world} has a 'lab:' mapping; a sweep draws the "
            "lab's beliefs itself (measurement errors about the base world)"
        )
    if args.out is not None:
        check_folder(args.out, "--out")
    return SweepParameters(args.trials, seed, trackers, dict(PERTURBATIONS)), scenario.truth


def _finished(folder, parameters, records, json_path):
    """A sweep folder with every record and its report is left as it is (exit 0); ``--json``
    gets its summary and records."""
    print(
        f"sweep: {folder} is finished ({len(records)} of {parameters.trials} trials, "
        f"its report written): nothing to run, left as it is"
    )
    if json_path is not None:
        summary = json.loads((folder / SUMMARY).read_text())
        write_text_atomically(json_path, json_text({**summary, "records": records}))
        if not is_stdout(json_path):
            print(f"  report: {json_path}")
    return 0


def run(args):
    if args.jobs < 1:
        raise InputError(f"--jobs must be at least 1, got {args.jobs}")
    if args.resume is not None:
        given = [f"--{name}" for name in FIXED_BY_THE_FOLDER if getattr(args, name) is not None]
        if given:
            raise InputError(
                f"--resume reads the sweep's parameters from {args.resume}; "
                f"{', '.join(given)} cannot be given with it"
            )
        parameters, world, done, length = read(args.resume)
    else:
        (parameters, world), done, length = _new_sweep(args), [], 0
    check_file(args.json, "--json")
    check_apart({"--json": args.json}, {"the world file": args.world})
    folder = args.out or args.resume
    if (
        args.json is not None
        and not is_stdout(args.json)
        and folder is not None
        and folder.resolve() in args.json.resolve().parents
    ):
        raise InputError(
            f"--json {args.json}: is inside the sweep's folder {folder}, which holds "
            "the sweep's own files; give a path outside it"
        )
    ran_on = executor_name(args.jobs, args.dask)
    try:
        todo = len(missing_seeds(trial_seeds(parameters.seed, parameters.trials), done))
    except ValueError as e:  # (a records.jsonl beside another sweep's sweep.json)
        raise InputError(f"--resume {folder}: {e}") from None
    if args.resume is not None and not todo and (folder / SUMMARY).is_file():
        return _finished(folder, parameters, done, args.json)
    with trial_executor(
        args.jobs, args.dask
    ) as executor:  # (an unreachable scheduler: exit 2, nothing written)
        if args.out is not None:
            start(args.out, parameters, world)
        part = {"executor": ran_on, "jobs": args.jobs}
        stream = RecordStream(folder, length, part) if folder is not None else None
        print(
            f"sweep: {todo} of {parameters.trials} trials to run, seed {parameters.seed}, on "
            f"{ran_on}, "
            f"trackers {', '.join(parameters.trackers)}"
            + (f", records to {stream.path}" if stream else ""),
            flush=True,
        )
        bar = TrialBar(parameters.trials, parameters.trackers, done, quiet=args.quiet)

        def landed(i, record):
            if stream is not None:
                stream.write(record)
            bar.update(record)

        try:
            result = sweep(
                world,
                parameters.trials,
                seed=parameters.seed,
                jobs=args.jobs,
                trackers=parameters.trackers,
                executor=executor,
                progress=landed,
                perturbations=parameters.perturbations,
                done=done,
            )
        except KeyboardInterrupt:
            bar.close()
            if stream is not None:
                print(
                    f"sweep: interrupted; {len(done) + stream.written} of {parameters.trials} "
                    f"records "
                    f"kept in {stream.path} (go on with --resume {folder})",
                    file=sys.stderr,
                )
            raise
        finally:
            bar.close()
            if stream is not None:
                stream.close()
    result["executor"] = ran_on
    result["parts"] = (
        stream.finish(result["wall_time_s"])
        if stream is not None
        else [{**part, "trials_run": todo, "wall_time_s": result["wall_time_s"]}]
    )
    result["wall_time_s"] = sum(p["wall_time_s"] for p in result["parts"])
    for line in summary_table(result):
        print(line)
    if folder is not None:
        write_sweep_report(folder, result)
        print(f"  report: {folder}/ (records.jsonl, summary.json, sweep.md, figures)")
    if args.json is not None:
        write_text_atomically(args.json, json_text(result))
        if not is_stdout(args.json):
            print(f"  report: {args.json}")
    return 0
