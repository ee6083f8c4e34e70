"""The mission's report: paper Fig 8, a y–z picture of the pass, report.json/.md and the output
folder.

Each flown tracker's outcome is reported side by side; the figures show the reported tracker, the
lab's default (``lab.mission.tracker``) when it was flown, else the first one flown.
"""

import dataclasses
import math
from pathlib import Path

from quadload_drake.common.errors import InputError
from quadload_drake.common.outputs import json_text, jsonable, write_all
from quadload_drake.common.tables import table_csv
from quadload_drake.geometry.clearance import BODIES
from quadload_drake.identification.logs import log_csv
from quadload_drake.mission.judging import outcome_line
from quadload_drake.report.diagrams import graph_files
from quadload_drake.report.figures import (
    fig7_figure,
    fig8_figure,
    figure_png,
    identification_figure,
    pass_figure,
)
from quadload_drake.report.meshcat_page import replay_html
from quadload_drake.world import Scenario, lab_differences

__all__ = [
    "reported_tracker",
    "fig8_png",
    "pass_png",
    "report_json",
    "report_markdown",
    "write_mission_outputs",
]

FIGURE_CAPTIONS = {
    "fig3.png": "Fig 3: identification flight — y_r and y_Q, ẏ_Q, ÿ_Q, measured and LOES y_e",
    "fig7.png": "Fig 7: the paper's nine planned swing-ups on its LOES (Eq 24), for comparison",
    "fig8.png": "Fig 8: desired (red solid) and flown (blue dashed) y_Q, ẏ_Q, ÿ_Q, y_e",
    "pass.png": "The pass in the y–z plane: wall and gap to scale, bodies around the crossing",
}


def reported_tracker(result):
    """The tracker the report and figures show: the world's default if flown, else the first
    flown; the default when nothing was flown (the pass was refused before take-off)."""
    default = result.lab.mission.tracker
    return (
        default if default in result.flights or not result.flights else next(iter(result.flights))
    )


def fig8_png(result, tracker) -> bytes:
    """:func:`~quadload_drake.report.figures.fig8_figure` as PNG bytes."""
    return figure_png(fig8_figure(result, tracker))


def pass_png(result, tracker) -> bytes:
    """:func:`~quadload_drake.report.figures.pass_figure` as PNG bytes."""
    return figure_png(pass_figure(result, tracker))


def report_json(result) -> dict:
    """The mission's numbers (report.json): identification, plan, solve times, the
    reported tracker's verdict, clearances and contacts, every tracker's outcome, timings."""
    tracker = reported_tracker(result)
    outcome = result.outcomes[tracker]
    mp, plan, est = result.mission_plan, result.mission_plan.plan, result.estimate
    least = outcome.min_clearance_m
    planned = (
        None
        if plan is None
        else {
            "cost": plan.cost,
            "tf": plan.tf,
            "x0": list(mp.spec.x0),
            "xf": list(mp.spec.xf),
            "z_cruise": mp.z_cruise,
            "dive_m": mp.dive_m,
            "slack": mp.slack,
            "terminal": mp.terminal,
            "predicted_clearance_m": mp.predicted_clearance_m,
            "model": plan.model,
            "solver": plan.solver,
            "method": plan.method,
            "status": plan.status,
            "details": plan.summary(),
        }
    )
    return jsonable(
        {
            "tracker": tracker,
            "passed": outcome.passed,
            "refused": outcome.refused,
            "reason": outcome.reason,
            "verdict": None if mp.verdict is None else mp.verdict.summary(),
            "cause": outcome.cause,
            "min_clearance_m": None if least is None else {body: least[body] for body in BODIES},
            "min_clearance_time_s": outcome.min_clearance_time_s,
            "contacts": list(outcome.contacts),
            "after_pass": None if outcome.after_pass is None else outcome.after_pass.to_json(),
            "identified": {
                "K": est.K,
                "wn": est.wn,
                "zeta": est.zeta,
                "fit_percent": est.fit_percent,
                "warnings": list(est.warnings),
                "details": est.summary(),
            },
            "plan": planned,
            "solve_times_s": {
                "plan_solve": None if plan is None else plan.solve_time_s,
                "plan_build": None if plan is None else plan.build_time_s,
                "planning_total": mp.planning_time_s,
                "identify": result.timings.get("identify_s"),
            },
            "trackers": {name: o.to_json() for name, o in result.outcomes.items()},
            "timings": result.timings,
            "world": dataclasses.asdict(result.world.window)
            | {"cable_length": result.world.cable.length},
            "lab_beliefs": lab_differences(Scenario(result.world, result.lab)),
        }
    )


def _cm(v):
    return "—" if v is None or not math.isfinite(v) else f"{v * 100:.1f}"


def report_markdown(result, figures) -> str:
    """report.json for people; ``figures`` maps relative file names to captions, shown inline."""
    r = report_json(result)
    tracker, ident, plan = r["tracker"], r["identified"], r["plan"]
    lines = ["# Through the window: mission report", ""]
    verdict = "REFUSED before take-off" if r["refused"] else "PASSED" if r["passed"] else "FAILED"
    lines += [
        f"**Tracker `{tracker}`: {verdict}** — {outcome_line(result.outcomes[tracker])} "
        f"(a pass needs every body ≥ 2 cm from every edge, no contact, and the vehicle at rest "
        f"within the room beyond the wall with the swing settled)."
    ]
    if tracker != result.lab.mission.tracker:
        lines += [
            "",
            f"The world's default tracker `{result.lab.mission.tracker}` was not flown; "
            f"this report shows `{tracker}`.",
        ]
    for c in r["contacts"]:
        lines += [
            f"- contact: {c['body']} hit the {c['edge']} edge at t = {c['t']:.3f} s, "
            f"(y, z) = ({c['y']:.3f}, {c['z']:.3f}) m"
        ]
    lines += [
        "",
        "## Every flight",
        "",
        "| flight | verdict | quad cm | cable cm | load cm | y_e(t_F) m | real-time factor | why |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, o in r["trackers"].items():
        least = o["min_clearance_m"] or {body: None for body in BODIES}
        flown = not o["refused"]
        lines.append(
            f"| `{name}` | {'refused' if not flown else 'passed' if o['passed'] else '**failed**'} "
            f"| "
            f"{_cm(least['quad'])} | {_cm(least['cable'])} | {_cm(least['load'])} | "
            f"{o['y_e_at_tf']:.3f} | {o['real_time_factor']:.1f} | {o['cause'] or ''} |"
            if flown
            else f"| `{name}` | refused | — | — | — | — | — | {o['cause']} |"
        )
    failed = [name for name, o in r["trackers"].items() if not o["passed"]]
    lines += [
        "",
        (
            "Failed: " + "; ".join(f"`{n}` — {r['trackers'][n]['cause']}" for n in failed) + "."
            if failed
            else "Every flight passed."
        ),
    ]
    warnings = "; ".join(ident["warnings"]) or "none"
    lines += [
        "",
        "## Identification (paper §IV-A, Eq 10–17)",
        "",
        f"LOES from the chirp flight's log: K = {ident['K']:.4f}, ω_n = {ident['wn']:.4f} rad/s, "
        f"ζ = {ident['zeta']:.4f}; fit {ident['fit_percent']:.1f} %; warnings: {warnings}.",
    ]
    if plan is None:
        lines += ["", "## Plan", "", f"None: {r['reason']}."]
    else:
        lines += _plan_lines(r, plan)
    lines += ["", "## Figures", ""]
    for name, caption in figures.items():
        lines += [f"![{caption}]({name})", "", f"*{caption}*", ""]
    timings = ", ".join(f"{k} {v:.2f} s" for k, v in r["timings"].items())
    lines += [
        "## Files",
        "",
        "- `replay.html`: the window flight in Meshcat (paper Fig 9), offline, one page",
        "- `idflight.csv`: the identification flight's mocap log; `window_flight.csv`: the window "
        "flight's mocap log with stage and reference; `plan.csv`: the 50 Hz set-points",
        "- `diagrams/`: the Drake diagrams' graphs",
        "",
        "## Timings",
        "",
        timings,
        "",
    ]
    return "\n".join(lines)


def _plan_lines(r, plan):
    lines = [
        "",
        "## Plan (Eq 21, 25–29)",
        "",
        f"From y_0 = {plan['x0'][0]:.2f} m to x_F = ({', '.join(f'{v:.2f}' for v in plan['xf'])}) "
        f"(chosen from the {plan['terminal']}) at cruise z = {plan['z_cruise']:.3f} m; "
        f"t_F = {plan['tf']:.2f} s, cost ∫ÿ² = {plan['cost']:.3f} m²/s³, {plan['model']} model, "
        f"{plan['solver']} ({plan['method']}; {plan['status']}) in "
        f"{r['solve_times_s']['plan_solve'] * 1e3:.1f} ms "
        f"(planning in all {r['solve_times_s']['planning_total']:.2f} s).",
    ]
    if plan["predicted_clearance_m"] is not None:
        lines[-1] += f" Predicted least clearance {_cm(plan['predicted_clearance_m'])} cm."
    rehearsal = None if r["verdict"] is None else r["verdict"]["rehearsal"]
    if rehearsal is not None:
        lines[-1] += (
            f" Rehearsed on the lab's model ({rehearsal['flights']} flights): least "
            f"clearance {_cm(rehearsal['least_clearance_m'])} cm ({rehearsal['body']}) "
            f"with a stage-III dive of {rehearsal['dive_m']:g} m"
            f"{' after a slack phase' if rehearsal['slack'] else ''}."
        )
    if r["verdict"] is not None:
        lines[-1] += " Verdict before stage II: " + (
            "go." if r["verdict"]["go"] else f"refused — {r['verdict']['reason']}."
        )
    return lines


def _window_flight_csv(record):
    """t, the captured markers, the stage and the reference (y_r, ẏ_r, ÿ_r, z_r), one row a
    frame."""
    columns = {
        "t": record.t,
        **dict(zip(("y_Q", "z_Q", "y_P", "z_P"), record.markers.T)),
        "stage": record.stage,
        **dict(zip(("y_r", "yd_r", "ydd_r", "z_r"), record.reference.T)),
    }
    return table_csv(columns, integers=("stage",))


def write_mission_outputs(result, out_dir) -> list:
    """Write the demo's folder into ``out_dir``, which must not exist or be empty:
    report.json/.md, fig3/fig7/fig8/pass PNGs, idflight/window_flight/plan CSVs, replay.html and
    diagrams/ (fig8, pass, window_flight and replay only when the pass was flown). Everything is
    made in memory first, then written all or none. Returns the paths written."""
    out = Path(out_dir)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise InputError(f"output folder {out} exists and is not empty (never overwritten)")
    tracker = reported_tracker(result)
    record = result.flights.get(tracker)  # None: refused before take-off, nothing flown
    files = {
        "fig3.png": figure_png(
            identification_figure(result.identification.flight_log(), result.estimate)
        ),
        "fig7.png": figure_png(fig7_figure(result.lab.hover.z)),
    }
    if record is not None:
        files["fig8.png"] = fig8_png(result, tracker)
        files["pass.png"] = pass_png(result, tracker)
    captions = {n: FIGURE_CAPTIONS[n] for n in FIGURE_CAPTIONS if n in files}
    files["report.json"] = json_text(report_json(result))
    files["report.md"] = report_markdown(result, captions)
    if record is not None:
        files["window_flight.csv"] = _window_flight_csv(record)
        files["replay.html"] = replay_html(result.world, record, result.plan_flown_by(tracker))
    if result.mission_plan.plan is not None:
        files["plan.csv"] = result.mission_plan.plan.setpoints_csv()
    files["idflight.csv"] = log_csv(result.identification.flight_log())
    paths = {out / name: data for name, data in files.items()}
    paths.update(graph_files(out / "diagrams", Scenario(result.world, result.lab)))
    return write_all(paths)
