"""``quadload-drake fly``: one window pass — of a given setpoint plan, of a mission file, or
planning itself.

The pass is judged before stage II on what the lab knows (``quadload_drake.mission.verdict``); a
mission
file (``plan --mission``) was judged when it was planned and is flown as it is. Exit status: 0
passed, 1 flown and failed (an abort included), 2 bad input, 3 refused before take-off.
"""

import math
from pathlib import Path

import numpy as np

from quadload_drake.common.errors import EXIT_FAILED, EXIT_OK, EXIT_REFUSED, InputError
from quadload_drake.common.outputs import check_apart, check_file, json_text, write_text_atomically
from quadload_drake.common.progress import stage_printer
from quadload_drake.common.tables import read_table
from quadload_drake.flights.identification_flight import fly_identification
from quadload_drake.flights.trackers import tracker_named
from quadload_drake.identification import identify
from quadload_drake.mission.beliefs import evidence_of, read_loes
from quadload_drake.mission.judging import fly_pass, outcome_line
from quadload_drake.mission.mission_file import read_mission
from quadload_drake.mission.planning_step import judge_plan, plan_mission
from quadload_drake.mission.verdict import stage_three_text
from quadload_drake.planning.setpoints import read_setpoints
from quadload_drake.world import TF_MAX_S, TRACKERS, Scenario, load_scenario

# The replanning tracker re-solves the swing on its own plan's spec (bounds, x_F, the cable of
# Eq 7), which a setpoint file does not carry; such a file is tracked with the LOES-state feedback.
SETPOINT_TRACKER = "tvlqr"


def add_arguments(parser):
    parser.add_argument(
        "--world",
        help="world YAML file (default: hummingbird); with --mission "
        "the truth the mission is judged on (default: the mission's own world)",
    )
    parser.add_argument(
        "--mission",
        type=Path,
        metavar="FILE",
        help="fly the mission file plan --mission wrote, as it was planned and judged",
    )
    parser.add_argument(
        "--plan",
        type=Path,
        help="setpoint CSV t,y_r,yd_r,ydd_r,y_e_pred and "
        "optionally z_r, one cruise altitude in m (plan --mission writes it; "
        "--z wins) (default: plan now)",
    )
    parser.add_argument(
        "--loes",
        help="the LOES: K,wn,zeta or the JSON file identify --json wrote "
        "(default: fly the chirp and identify)",
    )
    parser.add_argument(
        "--z",
        type=float,
        help="cruise altitude in m (default: from the window; for a "
        "given plan, its z_r column, or without one quad top and load bottom "
        "centred in the gap at its final y_e)",
    )
    parser.add_argument(
        "--tracker",
        choices=TRACKERS,
        help="stage-II tracker (default: the world's; "
        f"a --plan file's: the world's, or '{SETPOINT_TRACKER}' for 'replan')",
    )
    parser.add_argument(
        "--dive",
        type=float,
        help="stage-III dive in m: the quad sinks this much "
        "while it follows the load through (default: the rehearsal's choice; 0 for "
        "a given plan)",
    )
    parser.add_argument("--json", type=Path, required=True, help="where to write the outcome")
    parser.add_argument("--quiet", action="store_true", help="no stage lines on stderr")


def plan_altitude(path):
    """The cruise altitude (m) of a setpoint CSV's ``z_r`` column (``plan --mission`` writes it),
    None without one; a z_r that varies is bad input (one cruise altitude is flown)."""
    z_r = read_table(path, {"z_r": "z_r"}, optional=("z_r",)).get("z_r")
    if z_r is None or z_r.size == 0:
        return None
    if np.any(z_r != z_r[0]):
        raise InputError(
            f"{path}: z_r varies from {np.min(z_r):g} to {np.max(z_r):g} m; the "
            "window flight holds one cruise altitude (a constant z_r, or --z)"
        )
    return float(z_r[0])


def check_altitude(lab, z, name="--z"):
    """A cruise altitude must put the quad's centre inside the gap and the hanging load above the
    ground (the lab's window and cable): otherwise it is bad input."""
    w = lab.window
    top = w.gap_bottom + w.gap_height
    if not w.gap_bottom < z < top:
        raise InputError(
            f"{name} {z:g} m is outside the gap ({w.gap_bottom:g} to {top:g} m): the quad "
            "would fly into the wall"
        )
    if z - lab.cable.length - lab.load.radius <= 0.0:
        raise InputError(
            f"{name} {z:g} m puts the hanging load below the ground (cable "
            f"{lab.cable.length:g} m + load radius {lab.load.radius:g} m)"
        )


def _setpoint_tracker(asked, tracker, say):
    """The tracker of a setpoint file: the world's, or SETPOINT_TRACKER for 'replan' (which
    re-solves on a spec the file does not carry); 'replan' asked for by name is bad input."""
    if not tracker_named(tracker).replans:
        return tracker
    if asked:
        raise InputError(
            "--tracker replan re-solves the swing on its own plan's bounds and x_F, "
            f"which a setpoint file does not carry: give --tracker {SETPOINT_TRACKER} "
            "or paper, or fly without --plan"
        )
    say(
        f"the world's tracker 'replan' re-solves its own plans; a setpoint file is flown with "
        f"'{SETPOINT_TRACKER}'"
    )
    return SETPOINT_TRACKER


def _outcome_json(outcome, mission_plan, tracker, loes):
    """The outcome with the verdict and the mission's choices, as ``fly`` writes it."""
    verdict = {} if mission_plan.refused else {"verdict": mission_plan.verdict.summary()}
    return {
        **outcome.to_json(),
        **verdict,
        "tracker": tracker,
        "z_cruise": mission_plan.z_cruise,
        "dive_m": mission_plan.dive_m,
        "slack": mission_plan.slack,
        "loes": {"K": loes.K, "wn": loes.wn, "zeta": loes.zeta},
    }  # (NaN: null)


def _finish(args, outcome, mission_plan, tracker, loes):
    data = _outcome_json(outcome, mission_plan=mission_plan, tracker=tracker, loes=loes)
    write_text_atomically(args.json, json_text(data))
    print(outcome_line(outcome))
    if outcome.refused:
        return EXIT_REFUSED
    return EXIT_OK if outcome.passed else EXIT_FAILED


def fly_mission_file(args):
    """``fly --mission FILE``: the mission's plan, altitude, dive and stop flown as judged (no
    search, no new choice), with its tracker or ``--tracker``, on the truth ``--world``."""
    for option in ("plan", "loes", "z", "dive"):
        if getattr(args, option) is not None:
            raise InputError(
                f"--{option} does not combine with --mission (the mission file "
                "holds its plan, LOES, altitude and dive)"
            )
    check_file(args.json, "--json")
    check_apart(
        {"--json": args.json}, {"the mission file": args.mission, "the world file": args.world}
    )
    mission = read_mission(args.mission)
    truth = mission.lab if args.world is None else load_scenario(args.world).truth
    tracker = args.tracker or mission.tracker
    mission_plan = mission.mission_plan
    if not mission.refused:
        stage_printer(args.quiet)(
            f"window flight of {args.mission}, tracker '{tracker}', cruise z = "
            f"{mission_plan.z_cruise:.3f} m, {stage_three_text(mission_plan.rehearsal)} ..."
        )
    _, outcome = fly_pass(Scenario(truth, mission.lab), mission.loes, mission_plan, tracker=tracker)
    return _finish(args, outcome, mission_plan=mission_plan, tracker=tracker, loes=mission.loes)


def run(args):
    if args.mission is not None:
        return fly_mission_file(args)
    scenario = load_scenario(args.world)
    lab = scenario.lab
    check_file(args.json, "--json")
    check_apart({"--json": args.json}, {"the plan": args.plan, "the world file": args.world})
    z, name = args.z, "--z"
    if z is None and args.plan:
        z, name = plan_altitude(args.plan), f"{args.plan}'s z_r"
    if z is not None:
        check_altitude(lab, z, name)
    if args.dive is not None and not (math.isfinite(args.dive) and args.dive >= 0.0):
        raise InputError(f"--dive must be a finite non-negative height in m, got {args.dive:g}")
    if args.dive is not None and z is not None:
        check_altitude(lab, z - args.dive, f"{name} minus --dive")
    say = stage_printer(args.quiet)
    plan = read_setpoints(args.plan) if args.plan else None
    if plan is not None and plan.tf > TF_MAX_S:
        raise InputError(
            f"{args.plan}: t_F = {plan.tf:g} s is beyond the longest swing-up flown, {TF_MAX_S:g} s"
        )
    if args.loes:
        loes, evidence = read_loes(args.loes)
    else:
        say("identification flight ...")
        log = fly_identification(scenario).flight_log()
        estimate = identify(log, f_max=lab.chirp.f_max)
        loes, evidence = estimate.loes, evidence_of(estimate, log, lab)
        print(f"  K = {loes.K:.4f}, wn = {loes.wn:.4f} rad/s, zeta = {loes.zeta:.4f}")
    tracker = args.tracker or lab.mission.tracker
    if plan is None:
        say("planning the swing-up and rehearsing the pass ...")
        mission_plan = plan_mission(
            lab, loes, z_cruise=args.z, tracker=args.tracker, dive=args.dive, evidence=evidence
        )
    else:
        tracker = _setpoint_tracker(args.tracker, tracker, say)
        mission_plan = judge_plan(
            lab, loes, plan, z_cruise=z, tracker=tracker, dive=args.dive or 0.0, evidence=evidence
        )
    if not mission_plan.refused:
        say(
            f"window flight, tracker '{tracker}', cruise z = {mission_plan.z_cruise:.3f} m, "
            f"{stage_three_text(mission_plan.rehearsal)} ..."
        )  # (a go was rehearsed)
    _, outcome = fly_pass(scenario, loes, mission_plan, tracker=tracker)
    return _finish(args, outcome, mission_plan=mission_plan, tracker=tracker, loes=loes)
