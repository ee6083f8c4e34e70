"""``quadload-drake fly``: one window pass — of a given setpoint plan, or planning itself."""

import json
import math
from pathlib import Path

from quadload_drake.errors import InputError
from quadload_drake.flights import fly_identification
from quadload_drake.identification import identify
from quadload_drake.loes import Loes
from quadload_drake.mission import centred_altitude, evaluate_flight, plan_mission
from quadload_drake.outputs import write_text_atomically
from quadload_drake.planning.setpoints import read_setpoints
from quadload_drake.window_flight import TRACKERS, fly_window
from quadload_drake.world import load_scenario


def add_arguments(parser):
    parser.add_argument("--world", default="hummingbird", help="world YAML file (default: hummingbird)")
    parser.add_argument("--plan", type=Path, help="setpoint CSV t,y_r,yd_r,ydd_r,y_e_pred (default: plan now)")
    parser.add_argument("--loes", help="K,wn,zeta of the LOES (default: fly the chirp and identify)")
    parser.add_argument("--z", type=float, help="cruise altitude in m (default: from the window; for a "
                        "given plan, quad top and load bottom centred in the gap at its final y_e)")
    parser.add_argument("--tracker", choices=TRACKERS, help="stage-II tracker (default: the world's)")
    parser.add_argument("--json", type=Path, required=True, help="where to write the outcome")


def _loes(text):
    try:
        K, wn, zeta = (float(v) for v in text.split(","))
    except ValueError:
        raise InputError(f"--loes wants K,wn,zeta (three numbers), got {text!r}") from None
    if not (math.isfinite(K) and wn > 0 and zeta >= 0):
        raise InputError(f"--loes: need finite K, wn > 0 and zeta >= 0, got {text!r}")
    return Loes(K, wn, zeta)


def run(args):
    scenario = load_scenario(args.world)
    world, lab = scenario.truth, scenario.lab
    plan = read_setpoints(args.plan) if args.plan else None
    if args.loes:
        loes = _loes(args.loes)
    else:
        print("identification flight ...", flush=True)
        estimate = identify(fly_identification(scenario).flight_log(), f_max=lab.chirp.f_max)
        loes = estimate.loes
        print(f"  K = {loes.K:.4f}, wn = {loes.wn:.4f} rad/s, zeta = {loes.zeta:.4f}")
    if plan is None:
        mission_plan = plan_mission(lab, loes)
        plan, z = mission_plan.plan, mission_plan.z_cruise
    else:
        z = centred_altitude(lab, float(plan.y_e_pred[-1]))
    z = args.z if args.z is not None else z
    tracker = args.tracker or lab.mission.tracker
    print(f"window flight, tracker '{tracker}', cruise z = {z:.3f} m ...", flush=True)
    outcome = evaluate_flight(world, fly_window(scenario, plan, loes, z, tracker), plan)
    outcome.update({"tracker": tracker, "z_cruise": z, "loes": {"K": loes.K, "wn": loes.wn, "zeta": loes.zeta}})
    write_text_atomically(args.json, json.dumps(outcome, indent=2) + "\n")
    print(f"{'PASSED' if outcome['passed'] else 'FAILED'}" + (f": {outcome['cause']}" if outcome["cause"] else ""))
    return 0 if outcome["passed"] else 1
