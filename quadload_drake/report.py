"""The mission's report: paper Fig 8, a y–z picture of the pass, report.json/.md and the output folder.

Each flown tracker's outcome is reported side by side; the figures show the reported tracker, the
lab's default (``lab.mission.tracker``) when it was flown, else the first one flown.
"""

import dataclasses
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after the backend is chosen)
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Circle, Patch, Polygon, Rectangle  # noqa: E402

from quadload_drake.errors import InputError  # noqa: E402
from quadload_drake.mission import outcome_line  # noqa: E402
from quadload_drake.outputs import json_text, jsonable, write_all  # noqa: E402
from quadload_drake.systems.clearance import BODIES, body_geometry, wall_faces, wall_rectangles  # noqa: E402
from quadload_drake.systems.mode_switcher import ABORT, FOLLOW, HOVER, PASSED, SWING  # noqa: E402
from quadload_drake.window_flight import TRACKERS  # noqa: E402
from quadload_drake.world import Scenario, lab_differences  # noqa: E402

__all__ = ["reported_tracker", "fig8_figure", "fig8_png", "pass_figure", "pass_png", "report_json",
           "report_markdown", "write_mission_outputs"]

STAGE_NAMES = {HOVER: "I hover", SWING: "II swing-up", FOLLOW: "III follow the load",
               PASSED: "IV stop beyond", ABORT: "abort"}
SNAPSHOTS = 7           # body outlines drawn around the crossing in the pass picture
NEAR_WALL_M = 0.6       # m: the crossing is while quad or load is this close to the wall (in y)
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
    return default if default in result.flights or not result.flights else next(iter(result.flights))


def _plan_of(result, tracker):
    """The plan ``tracker`` flew: the mission's plan for the trackers, None for a baseline
    flown on a plan of its own."""
    return result.mission_plan.plan if tracker in TRACKERS else None


def _stage_changes(record):
    """[(t, stage)] at the flight's start and wherever the stage changes."""
    stage = record.stage.astype(int)
    starts = np.concatenate([[0], np.flatnonzero(np.diff(stage)) + 1])
    return [(float(record.t[i]), int(stage[i])) for i in starts]


def fig8_figure(result, tracker):
    """Paper Fig 8 for ``tracker``'s window flight: desired (red solid) and flown (blue dashed)
    (a) y_Q, (b) ẏ_Q, (c) ÿ_Q, (d) y_e over the whole flight, stage boundaries marked.

    Desired: the mode switcher's reference (y_r, ẏ_r, ÿ_r) and the plan's y_e over stage II.
    Flown: the plant's true state, y_Q, ẏ_Q and y_e = r sin θ, and ÿ_Q as the central difference
    of the true ẏ_Q at the 100 Hz samples (no smoothing; the cable's jerks show as spikes).
    """
    record = result.flights[tracker]
    plan = _plan_of(result, tracker)
    t, x = record.t, record.state
    flown = (x[:, 0], x[:, 5], np.gradient(x[:, 5], t), x[:, 4] * np.sin(x[:, 3]))
    desired = [record.reference[:, 0], record.reference[:, 1], record.reference[:, 2], None]
    if plan is not None:
        tau = t - result.lab.mission.start
        desired[3] = np.where((tau >= 0.0) & (tau <= plan.tf), plan.y_e_pred(tau), np.nan)
    fig, axes = plt.subplots(4, 1, sharex=True, figsize=(8.0, 9.0), constrained_layout=True)
    labels = ("(a) $y_Q$ (m)", r"(b) $\dot y_Q$ (m/s)", r"(c) $\ddot y_Q$ (m/s$^2$)", "(d) $y_e$ (m)")
    for ax, want, got, label in zip(axes, desired, flown, labels):
        if want is not None:
            ax.plot(t, want, "r-", lw=1.2, label="desired")
        ax.plot(t, got, "b--", lw=1.2, label="flown (true state)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    changes = _stage_changes(record)
    spans = [(t0, t1, stage) for (t0, stage), (t1, _) in zip(changes, changes[1:] + [(float(t[-1]), None)])]
    for k, (t0, t1, stage) in enumerate(spans):  # each stage a band, named above the top panel
        for ax in axes:
            ax.axvspan(t0, t1, color="0.5" if k % 2 else "1.0", alpha=0.08, lw=0)
        short = t1 - t0 < 1.5  # a short stage's name goes one row higher, clear of its neighbours
        axes[0].annotate(STAGE_NAMES.get(stage, str(stage)), (0.5 * (t0 + t1), 1.0),
                         xycoords=("data", "axes fraction"), xytext=(0, 3 + 11 * (short and k % 2)),
                         textcoords="offset points", ha="center", va="bottom", fontsize=8, color="0.25")
    axes[0].legend(loc="lower right", fontsize=8)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle(f"Fig 8 — window flight, tracker '{tracker}'", fontsize=10)
    return fig


def _interpolated_state(record, t):
    """The plant state at time t, linear between the 100 Hz samples."""
    return np.array([np.interp(t, record.t, column) for column in record.state.T])


def _nearest_on_segments(points, closed, target):
    """The point of the polyline ``points`` (closed: a polygon outline) nearest ``target``."""
    ends = np.vstack([points, points[:1]]) if closed else points
    best, nearest = math.inf, points[0]
    for a, b in zip(ends[:-1], ends[1:]):
        s = np.clip(np.dot(target - a, b - a) / max(np.dot(b - a, b - a), 1e-12), 0.0, 1.0)
        p = a + s * (b - a)
        if np.linalg.norm(p - target) < best:
            best, nearest = np.linalg.norm(p - target), p
    return nearest


def _draw_bodies(ax, world, x, alpha, colour="k"):
    shapes = body_geometry(world, x)
    ax.add_patch(Polygon(shapes["quad"], closed=True, fc="tab:blue", ec=colour, alpha=alpha, lw=0.8))
    ax.plot(*shapes["cable"].T, color=colour, alpha=alpha, lw=0.8)
    ax.add_patch(Circle(shapes["load"]["centre"], shapes["load"]["radius"], fc="tab:green", ec=colour,
                        alpha=alpha, lw=0.8))
    return shapes


def _body_point(shapes, body, wall_point):
    """The point of ``body`` nearest the wall point (for drawing the clearance)."""
    if body == "load":
        c, r = shapes["load"]["centre"], shapes["load"]["radius"]
        d = wall_point - c
        return c + r * d / max(np.linalg.norm(d), 1e-12)
    return _nearest_on_segments(shapes[body], body == "quad", wall_point)


def _crossing(world, x, load):
    """Sample indices (first, last) of the crossing: from the leading body coming within
    NEAR_WALL_M of the wall (in y) until quad and load are both past it (or the flight's end);
    the whole flight when nothing comes near (an abort)."""
    w = world.window
    ahead = np.maximum(x[:, 0], load[:, 0]) > w.wall_y - NEAR_WALL_M
    if not ahead.any():
        return 0, len(x) - 1
    first = int(np.argmax(ahead))
    past = (np.minimum(x[:, 0] - world.quadrotor.arm_length, load[:, 0] - world.load.radius)
            > wall_faces(w)[1])
    past[:first] = False
    return first, int(np.argmax(past)) if past.any() else len(x) - 1


def pass_figure(result, tracker):
    """The pass in the y–z plane for ``tracker`` (the scene of paper Fig 6 and Fig 11): the wall
    with its gap to scale, the quad and load paths (blue, green dotted, as Fig 9), the bodies at
    instants around the crossing (box, cable segment, load circle: ``body_geometry``), and each
    body's closest approach drawn at its exact time with its clearance in cm; contacts in red."""
    world, record = result.world, result.flights[tracker]
    w, outcome = world.window, result.outcomes[tracker]
    top = w.gap_bottom + w.gap_height
    fig, ax = plt.subplots(figsize=(9.0, 6.0), constrained_layout=True)
    for y0, y1, z0, z1 in wall_rectangles(w).values():
        z0, z1 = max(z0, 0.0), min(z1, top + 1.0)
        ax.add_patch(Rectangle((y0, z0), y1 - y0, z1 - z0, fc="sienna", ec="k", alpha=0.7))
    x = record.state
    load = np.array([body_geometry(world, s)["load"]["centre"] for s in x])
    ax.plot(x[:, 0], x[:, 1], ":", color="tab:blue", lw=1.0, label="quad path")
    ax.plot(load[:, 0], load[:, 1], ":", color="tab:green", lw=1.0, label="load path")
    first, last = _crossing(world, x, load)
    for k, i in enumerate(np.linspace(first, last, SNAPSHOTS).astype(int)):
        _draw_bodies(ax, world, x[i], 0.15 + 0.35 * k / (SNAPSHOTS - 1), "0.3")
    clearance = record.clearance
    for k, (body, colour) in enumerate(zip(BODIES, ("tab:blue", "k", "tab:green"))):
        d, t_min = clearance["min_clearance_m"][body], clearance["min_clearance_time_s"][body]
        if not math.isfinite(t_min):
            continue
        shapes = _draw_bodies(ax, world, _interpolated_state(record, t_min), 0.9, colour)
        wall_point = np.asarray(clearance["min_clearance_point_m"][body], float)
        ax.plot(*np.column_stack([wall_point, _body_point(shapes, body, wall_point)]), "-",
                color="m", lw=1.5)
        ax.plot(*wall_point, "o", color="m", ms=4)
        ax.annotate(f"{body} {d * 100:.1f} cm at {t_min:.2f} s", wall_point,  # left of the wall,
                    xytext=(-12, 14 - 14 * k), textcoords="offset points", ha="right",  # clear of
                    fontsize=8, color="m", bbox={"fc": "white", "alpha": 0.85, "lw": 0})  # bodies
    for contact in clearance["contacts"]:
        ax.plot(contact["y"], contact["z"], "rX", ms=10)
    if clearance["contacts"]:  # listed in a corner: contacts and closest approaches coincide
        ax.text(0.98, 0.02, "\n".join(f"{c['body']} hit the {c['edge']} edge at {c['t']:.2f} s"
                                      for c in clearance["contacts"]),
                transform=ax.transAxes, ha="right", va="bottom", fontsize=8, color="r")
    ax.set(xlim=(w.wall_y - 1.6, w.wall_y + 1.6), ylim=(0.0, top + 0.8), aspect="equal",
           xlabel="y (m)", ylabel="z (m)")
    verdict = "passed" if outcome["passed"] else f"failed: {outcome['cause']}"
    ax.set_title(f"The pass, tracker '{tracker}' — {verdict}", fontsize=10)
    handles, _ = ax.get_legend_handles_labels()
    handles += [Patch(fc="sienna", ec="k", alpha=0.7, label="wall"),
                Patch(fc="tab:blue", ec="0.3", alpha=0.3, label="bodies around the crossing"),
                Patch(fc="tab:blue", ec="k", alpha=0.9, label="each body at its closest approach"),
                Line2D([], [], color="m", lw=1.5, marker="o", ms=4, label="least clearance")]
    ax.legend(handles=handles, loc="upper left", fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def _png(fig):
    from quadload_drake.commands.figures import figure_png
    return figure_png(fig)


def fig8_png(result, tracker) -> bytes:
    """:func:`fig8_figure` as PNG bytes."""
    return _png(fig8_figure(result, tracker))


def pass_png(result, tracker) -> bytes:
    """:func:`pass_figure` as PNG bytes."""
    return _png(pass_figure(result, tracker))


def report_json(result) -> dict:
    """The mission's numbers (issue 5's report.json): identification, plan, solve times, the
    reported tracker's verdict, clearances and contacts, every tracker's outcome, timings."""
    tracker = reported_tracker(result)
    outcome = result.outcomes[tracker]
    mp, plan, est = result.mission_plan, result.mission_plan.plan, result.estimate
    least = outcome["min_clearance_m"]
    planned = None if plan is None else {
        "cost": plan.cost, "tf": plan.tf, "x0": list(mp.spec.x0), "xf": list(mp.spec.xf),
        "z_cruise": mp.z_cruise, "dive_m": mp.dive_m, "terminal": mp.terminal,
        "predicted_clearance_m": mp.predicted_clearance_m, "model": plan.model,
        "solver": plan.solver, "method": plan.method, "status": plan.status,
        "details": plan.summary()}
    return jsonable({
        "tracker": tracker,
        "passed": outcome["passed"],
        "refused": outcome["refused"],
        "reason": outcome.get("reason"),
        "verdict": None if mp.verdict is None else mp.verdict.summary(),
        "cause": outcome["cause"],
        "min_clearance_m": None if least is None else {body: least[body] for body in BODIES},
        "min_clearance_time_s": outcome["min_clearance_time_s"],
        "contacts": outcome["contacts"],
        "after_pass": outcome.get("after_pass"),
        "identified": {"K": est.K, "wn": est.wn, "zeta": est.zeta, "fit_percent": est.fit_percent,
                       "warnings": list(est.warnings), "details": est.summary()},
        "plan": planned,
        "solve_times_s": {"plan_solve": None if plan is None else plan.solve_time_s,
                          "plan_build": None if plan is None else plan.build_time_s,
                          "planning_total": mp.planning_time_s,
                          "identify": result.timings.get("identify_s")},
        "trackers": result.outcomes,
        "timings": result.timings,
        "world": dataclasses.asdict(result.world.window) | {"cable_length": result.world.cable.length},
        "lab_beliefs": lab_differences(Scenario(result.world, result.lab)),
    })


def _cm(v):
    return "—" if v is None or not math.isfinite(v) else f"{v * 100:.1f}"


def report_markdown(result, figures) -> str:
    """report.json for people; ``figures`` maps relative file names to captions, shown inline."""
    r = report_json(result)
    tracker, ident, plan = r["tracker"], r["identified"], r["plan"]
    lines = ["# Through the window: mission report", ""]
    verdict = ("REFUSED before take-off" if r["refused"] else "PASSED" if r["passed"] else "FAILED")
    lines += [f"**Tracker `{tracker}`: {verdict}** — {outcome_line(r['trackers'][tracker])} "
              f"(a pass needs every body ≥ 2 cm from every edge, no contact, and the vehicle at rest "
              f"within the room beyond the wall with the swing settled)."]
    if tracker != result.lab.mission.tracker:
        lines += ["", f"The world's default tracker `{result.lab.mission.tracker}` was not flown; "
                      f"this report shows `{tracker}`."]
    for c in r["contacts"]:
        lines += [f"- contact: {c['body']} hit the {c['edge']} edge at t = {c['t']:.3f} s, "
                  f"(y, z) = ({c['y']:.3f}, {c['z']:.3f}) m"]
    lines += ["", "## Every flight", "",
              "| flight | verdict | quad cm | cable cm | load cm | y_e(t_F) m | real-time factor | why |",
              "|---|---|---|---|---|---|---|---|"]
    for name, o in r["trackers"].items():
        least = o["min_clearance_m"] or {body: None for body in BODIES}
        flown = not o["refused"]
        lines.append(f"| `{name}` | {'refused' if not flown else 'passed' if o['passed'] else '**failed**'} | "
                     f"{_cm(least['quad'])} | {_cm(least['cable'])} | {_cm(least['load'])} | "
                     f"{o['y_e_at_tf']:.3f} | {o['real_time_factor']:.1f} | {o['cause'] or ''} |" if flown else
                     f"| `{name}` | refused | — | — | — | — | — | {o['cause']} |")
    failed = [name for name, o in r["trackers"].items() if not o["passed"]]
    lines += ["", ("Failed: " + "; ".join(f"`{n}` — {r['trackers'][n]['cause']}" for n in failed) + "."
                   if failed else "Every flight passed.")]
    warnings = "; ".join(ident["warnings"]) or "none"
    lines += ["", "## Identification (paper §IV-A, Eq 10–17)", "",
              f"LOES from the chirp flight's log: K = {ident['K']:.4f}, ω_n = {ident['wn']:.4f} rad/s, "
              f"ζ = {ident['zeta']:.4f}; fit {ident['fit_percent']:.1f} %; warnings: {warnings}."]
    if plan is None:
        lines += ["", "## Plan", "", f"None: {r['reason']}."]
    else:
        lines += _plan_lines(r, plan)
    lines += ["", "## Figures", ""]
    for name, caption in figures.items():
        lines += [f"![{caption}]({name})", "", f"*{caption}*", ""]
    timings = ", ".join(f"{k} {v:.2f} s" for k, v in r["timings"].items())
    lines += ["## Files", "",
              "- `replay.html`: the window flight in Meshcat (paper Fig 9), offline, one page",
              "- `idflight.csv`: the identification flight's mocap log; `window_flight.csv`: the window "
              "flight's mocap log with stage and reference; `plan.csv`: the 50 Hz set-points",
              "- `diagrams/`: the Drake diagrams' graphs", "", "## Timings", "", timings, ""]
    return "\n".join(lines)


def _plan_lines(r, plan):
    lines = ["", "## Plan (Eq 21, 25–29)", "",
              f"From y_0 = {plan['x0'][0]:.2f} m to x_F = ({', '.join(f'{v:.2f}' for v in plan['xf'])}) "
              f"(chosen from the {plan['terminal']}) at cruise z = {plan['z_cruise']:.3f} m; "
              f"t_F = {plan['tf']:.2f} s, cost ∫ÿ² = {plan['cost']:.3f} m²/s³, {plan['model']} model, "
              f"{plan['solver']} ({plan['method']}; {plan['status']}) in "
              f"{r['solve_times_s']['plan_solve'] * 1e3:.1f} ms "
              f"(planning in all {r['solve_times_s']['planning_total']:.2f} s)."]
    if plan["predicted_clearance_m"] is not None:
        lines[-1] += f" Predicted least clearance {_cm(plan['predicted_clearance_m'])} cm."
    rehearsal = None if r["verdict"] is None else r["verdict"]["rehearsal"]
    if rehearsal is not None:
        lines[-1] += (f" Rehearsed on the lab's model ({rehearsal['flights']} flights): least "
                      f"clearance {_cm(rehearsal['least_clearance_m'])} cm ({rehearsal['body']}) "
                      f"with a stage-III dive of {rehearsal['dive_m']:g} m.")
    if r["verdict"] is not None:
        lines[-1] += " Verdict before stage II: " + ("go." if r["verdict"]["go"] else
                                                     f"refused — {r['verdict']['reason']}.")
    return lines


def _window_flight_csv(record):
    """t, the captured markers, the stage and the reference (y_r, ẏ_r, ÿ_r, z_r), one row a frame."""
    header = "t,y_Q,z_Q,y_P,z_P,stage,y_r,yd_r,ydd_r,z_r"
    rows = [f"{t:.17g}," + ",".join(f"{v:.17g}" for v in m) + f",{int(s)}," + ",".join(f"{v:.17g}" for v in ref)
            for t, m, s, ref in zip(record.t, record.markers, record.stage, record.reference)]
    return "\n".join([header] + rows) + "\n"


def write_mission_outputs(result, out_dir) -> list:
    """Write the demo's folder into ``out_dir``, which must not exist or be empty:
    report.json/.md, fig3/fig7/fig8/pass PNGs, idflight/window_flight/plan CSVs, replay.html and
    diagrams/ (fig8, pass, window_flight and replay only when the pass was flown). Everything is
    made in memory first, then written all or none. Returns the paths written."""
    from quadload_drake.commands import diagrams
    from quadload_drake.commands.figures import FIGURES
    from quadload_drake.identification.figure import identification_figure_png
    from quadload_drake.identification.logs import log_csv
    from quadload_drake.replay import replay_html
    out = Path(out_dir)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise InputError(f"output folder {out} exists and is not empty (never overwritten)")
    tracker = reported_tracker(result)
    record = result.flights.get(tracker)  # None: refused before take-off, nothing flown
    files = {
        "fig3.png": identification_figure_png(result.identification.flight_log(), result.estimate),
        "fig7.png": _png(FIGURES["fig7"][1](Scenario(result.world, result.lab))),
    }
    if record is not None:
        files["fig8.png"] = fig8_png(result, tracker)
        files["pass.png"] = pass_png(result, tracker)
    captions = {n: FIGURE_CAPTIONS[n] for n in FIGURE_CAPTIONS if n in files}
    files["report.json"] = json_text(report_json(result))
    files["report.md"] = report_markdown(result, captions)
    if record is not None:
        files["window_flight.csv"] = _window_flight_csv(record)
        files["replay.html"] = replay_html(result.world, record, _plan_of(result, tracker))
    if result.mission_plan.plan is not None:
        files["plan.csv"] = result.mission_plan.plan.setpoints_csv()
    files["idflight.csv"] = log_csv(result.identification.flight_log())
    paths = {out / name: data for name, data in files.items()}
    paths.update(diagrams.graph_files(out / "diagrams", Scenario(result.world, result.lab)))
    return write_all(paths)
