"""The paper's figures and a picture of the pass, as matplotlib figures.

Fig 3 (``identification_figure``: the identification flight and its fit), Fig 7
(``swing_figure``, ``fig7_figure``: planned swing-ups), Fig 8 (``fig8_figure``: a window flight,
desired against flown) and the pass in the y–z plane (``pass_figure``). Each returns a
``matplotlib.figure.Figure`` made without pyplot, so no backend is chosen and no global figure
is kept; ``figure_png`` renders one to PNG bytes.
"""

import io
import math

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch, Polygon, Rectangle

from quadload_drake.geometry.clearance import BODIES, body_geometry, wall_faces, wall_rectangles
from quadload_drake.identification import differentiate
from quadload_drake.identification.loes import PAPER_LOES
from quadload_drake.planning.collocation import plan_swing
from quadload_drake.planning.spec import paper_cases
from quadload_drake.systems.mode_switcher import Stage
from quadload_drake.systems.plant import PlantState, load_position, swing_offset

__all__ = [
    "identification_figure",
    "swing_figure",
    "fig7_figure",
    "fig8_figure",
    "pass_figure",
    "figure_png",
    "FIG3_DPI",
    "FIGURE_DPI",
]

FIGURE_DPI = 120  # dots per inch of the PNGs
FIG3_DPI = 100  # of Fig 3's
DISPLAY_HALF_WIDTH_S = 0.25  # s: a wider Savitzky–Golay window, only to show ÿ_Q under the noise
Y0_COLOURS = {1.0: "red", 0.0: "green", -1.0: "blue"}  # Fig 7 caption
TF_STYLES = {3.0: "dotted", 5.0: "dashed", 7.0: "solid"}  # Fig 7 caption
STAGE_NAMES = {
    Stage.HOVER: "I hover",
    Stage.SWING: "II swing-up",
    Stage.FOLLOW: "III follow the load",
    Stage.PASSED: "IV stop beyond",
    Stage.ABORT: "abort",
}
SNAPSHOTS = 7  # body outlines drawn around the crossing in the pass picture
NEAR_WALL_M = 0.6  # m: the crossing is while quad or load is this close to the wall (in y)


def figure_png(fig) -> bytes:
    """``fig`` as PNG bytes, at the figure's own resolution."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi="figure")
    return buffer.getvalue()


def identification_figure(log, estimate):
    """Paper Fig 3 from a log (``FlightLog``) and its identification (``LoesEstimate``):
    (a) y_r (when known) and y_Q, (b) ẏ_Q, (c) ÿ_Q, (d) measured y_e and the y_e the identified
    LOES predicts."""
    fs = log.rate_hz
    M = (log.n - estimate.N) // 2
    t = estimate.t
    fig = Figure(figsize=(7.0, 8.0), dpi=FIG3_DPI, layout="constrained")
    axes = fig.subplots(4, 1, sharex=True)
    if log.y_r is not None:
        axes[0].plot(log.t, log.y_r, "k--", lw=1.0, label="$y_r$")
    axes[0].plot(log.t, log.y_Q, "r", lw=1.0, label="$y_Q$")
    axes[0].set_ylabel("$y_Q$ (m)")
    axes[0].legend(loc="upper left")
    axes[1].plot(t, differentiate.derivative(log.y_Q, fs, M, 1), "r", lw=1.0)
    axes[1].set_ylabel(r"$\dot y_Q$ (m/s)")
    axes[2].plot(t, estimate.u, color="r", alpha=0.35, lw=0.8, label="used (in-band exact)")
    wide = int(DISPLAY_HALF_WIDTH_S * fs)
    if log.n > 2 * wide + 1:
        axes[2].plot(
            log.t[wide : log.n - wide],
            differentiate.derivative(log.y_Q, fs, wide, 2),
            "r",
            lw=1.2,
            label=f"smoothed over {2 * DISPLAY_HALF_WIDTH_S:g} s (display)",
        )
        axes[2].legend(loc="upper left")
    axes[2].set_ylabel(r"$\ddot y_Q$ (m/s$^2$)")
    axes[3].plot(t, estimate.y_e, "r", lw=1.0, label="measured")
    axes[3].plot(
        t,
        estimate.y_e_model,
        "b--",
        lw=1.0,
        label=f"LOES K={estimate.K:.4g}, ω_n={estimate.wn:.4g}, ζ={estimate.zeta:.3g}",
    )
    axes[3].set_ylabel("$y_e$ (m)")
    axes[3].set_xlabel("t (s)")
    axes[3].legend(loc="upper left")
    for label, ax in zip("abcd", axes):
        ax.set_title(f"({label})", loc="left", fontsize=9)
        ax.grid(alpha=0.3)
    return fig


def swing_figure(plans_and_styles, hover_z=1.5):
    """Fig 7's four panels for (plan, matplotlib line style) pairs: (a) the load path in the
    y–z plane (y_P = y_Q + y_e, z_P = z_Q − √(L² − y_e²), Eq 1, the quad at ``hover_z``),
    (b) y_Q, (c) ẏ_Q, (d) ÿ_Q."""
    fig = Figure(figsize=(10, 7), dpi=FIGURE_DPI)
    axes = fig.subplots(2, 2)
    for plan, style in plans_and_styles:
        t = np.linspace(0.0, plan.tf, 701)
        y, yd, ydd = plan.reference(t)
        y_e = plan.y_e_pred(t)
        L = plan.pendulum_length
        axes[0, 0].plot(y + y_e, hover_z - np.sqrt(np.maximum(L**2 - y_e**2, 0.0)), **style)
        for ax, v in zip((axes[0, 1], axes[1, 0], axes[1, 1]), (y, yd, ydd)):
            ax.plot(t, v, **style)
    labels = [
        ("(a) load path", "y_P (m)", "z_P (m)"),
        ("(b) quadrotor position", "t (s)", "y_Q (m)"),
        ("(c) quadrotor velocity", "t (s)", "ẏ_Q (m/s)"),
        ("(d) quadrotor acceleration", "t (s)", "ÿ_Q (m/s²)"),
    ]
    for ax, (title, xlabel, ylabel) in zip(axes.ravel(), labels):
        ax.set(title=title, xlabel=xlabel, ylabel=ylabel)
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig


def fig7_figure(hover_z):
    """Fig 7: the nine (y_0, t_F) swing-ups of Eq 25–29 planned on the paper's LOES (Eq 24),
    the load's path drawn below the hover altitude ``hover_z`` (m)."""
    pairs = []
    for (y0, tf), spec in paper_cases():
        plan = plan_swing(PAPER_LOES, spec, verify=False)
        pairs.append(
            (
                plan,
                {
                    "color": Y0_COLOURS[y0],
                    "linestyle": TF_STYLES[tf],
                    "label": f"y0={y0:g} m, tF={tf:g} s",
                },
            )
        )
    fig = swing_figure(pairs, hover_z)
    fig.legend(*fig.axes[1].get_legend_handles_labels(), loc="lower center", ncol=5, fontsize=7)
    fig.tight_layout(rect=(0.0, 0.07, 1.0, 1.0))  # the legend below the panels, hiding no curve
    return fig


def _stage_changes(record):
    """[(t, Stage)] at the flight's start and wherever the stage changes."""
    stage = record.stage.astype(int)
    starts = np.concatenate([[0], np.flatnonzero(np.diff(stage)) + 1])
    return [(float(record.t[i]), Stage(int(stage[i]))) for i in starts]


def fig8_figure(result, tracker):
    """Paper Fig 8 for ``tracker``'s window flight: desired (red solid) and flown (blue dashed)
    (a) y_Q, (b) ẏ_Q, (c) ÿ_Q, (d) y_e over the whole flight, stage boundaries marked.

    Desired: the mode switcher's reference (y_r, ẏ_r, ÿ_r) and the plan's y_e over stage II.
    Flown: the plant's true state, y_Q, ẏ_Q and y_e = r sin θ, and ÿ_Q as the central difference
    of the true ẏ_Q at the 100 Hz samples (no smoothing; the cable's jerks show as spikes).
    """
    record = result.flights[tracker]
    plan = result.plan_flown_by(tracker)
    t, x = record.t, PlantState(record.state.T)
    flown = (x.y_Q, x.yd_Q, np.gradient(x.yd_Q, t), swing_offset(record.state))
    desired = [record.reference[:, 0], record.reference[:, 1], record.reference[:, 2], None]
    if plan is not None:
        tau = t - result.lab.mission.start
        desired[3] = np.where((tau >= 0.0) & (tau <= plan.tf), plan.y_e_pred(tau), np.nan)
    fig = Figure(figsize=(8.0, 9.0), dpi=FIGURE_DPI, layout="constrained")
    axes = fig.subplots(4, 1, sharex=True)
    labels = (
        "(a) $y_Q$ (m)",
        r"(b) $\dot y_Q$ (m/s)",
        r"(c) $\ddot y_Q$ (m/s$^2$)",
        "(d) $y_e$ (m)",
    )
    for ax, want, got, label in zip(axes, desired, flown, labels):
        if want is not None:
            ax.plot(t, want, "r-", lw=1.2, label="desired")
        ax.plot(t, got, "b--", lw=1.2, label="flown (true state)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    changes = _stage_changes(record)
    spans = [
        (t0, t1, stage)
        for (t0, stage), (t1, _) in zip(changes, changes[1:] + [(float(t[-1]), None)])
    ]
    for k, (t0, t1, stage) in enumerate(spans):  # each stage a band, named above the top panel
        for ax in axes:
            ax.axvspan(t0, t1, color="0.5" if k % 2 else "1.0", alpha=0.08, lw=0)
        short = t1 - t0 < 1.5  # a short stage's name goes one row higher, clear of its neighbours
        axes[0].annotate(
            STAGE_NAMES[stage],
            (0.5 * (t0 + t1), 1.0),
            xycoords=("data", "axes fraction"),
            xytext=(0, 3 + 11 * (short and k % 2)),
            textcoords="offset points",
            ha="center",
            va="bottom",
            fontsize=8,
            color="0.25",
        )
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
    ax.add_patch(Polygon(shapes.quad, closed=True, fc="tab:blue", ec=colour, alpha=alpha, lw=0.8))
    ax.plot(*shapes.cable.T, color=colour, alpha=alpha, lw=0.8)
    ax.add_patch(
        Circle(
            shapes.load.centre, shapes.load.radius, fc="tab:green", ec=colour, alpha=alpha, lw=0.8
        )
    )
    return shapes


def _body_point(shapes, body, wall_point):
    """The point of ``body`` nearest the wall point (for drawing the clearance)."""
    if body == "load":
        c, r = shapes.load
        d = wall_point - c
        return c + r * d / max(np.linalg.norm(d), 1e-12)
    return _nearest_on_segments(getattr(shapes, body), body == "quad", wall_point)


def _crossing(world, x, load):
    """Sample indices (first, last) of the crossing: from the leading body coming within
    NEAR_WALL_M of the wall (in y) until quad and load are both past it (or the flight's end);
    the whole flight when nothing comes near (an abort)."""
    w = world.window
    ahead = np.maximum(x[:, 0], load[:, 0]) > w.wall_y - NEAR_WALL_M
    if not ahead.any():
        return 0, len(x) - 1
    first = int(np.argmax(ahead))
    past = (
        np.minimum(x[:, 0] - world.quadrotor.arm_length, load[:, 0] - world.load.radius)
        > wall_faces(w)[1]
    )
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
    fig = Figure(figsize=(9.0, 6.0), dpi=FIGURE_DPI, layout="constrained")
    ax = fig.subplots()
    for y0, y1, z0, z1 in wall_rectangles(w).values():
        z0, z1 = max(z0, 0.0), min(z1, top + 1.0)
        ax.add_patch(Rectangle((y0, z0), y1 - y0, z1 - z0, fc="sienna", ec="k", alpha=0.7))
    x = record.state
    load = np.column_stack(load_position(x))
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
        ax.plot(
            *np.column_stack([wall_point, _body_point(shapes, body, wall_point)]),
            "-",
            color="m",
            lw=1.5,
        )
        ax.plot(*wall_point, "o", color="m", ms=4)
        ax.annotate(
            f"{body} {d * 100:.1f} cm at {t_min:.2f} s",
            wall_point,  # left of the wall,
            xytext=(-12, 14 - 14 * k),
            textcoords="offset points",
            ha="right",  # clear of
            fontsize=8,
            color="m",
            bbox={"fc": "white", "alpha": 0.85, "lw": 0},
        )  # bodies
    for contact in clearance["contacts"]:
        ax.plot(contact["y"], contact["z"], "rX", ms=10)
    if clearance["contacts"]:  # listed in a corner: contacts and closest approaches coincide
        ax.text(
            0.98,
            0.02,
            "\n".join(
                f"{c['body']} hit the {c['edge']} edge at {c['t']:.2f} s"
                for c in clearance["contacts"]
            ),
            transform=ax.transAxes,
            ha="right",
            va="bottom",
            fontsize=8,
            color="r",
        )
    ax.set(
        xlim=(w.wall_y - 1.6, w.wall_y + 1.6),
        ylim=(0.0, top + 0.8),
        aspect="equal",
        xlabel="y (m)",
        ylabel="z (m)",
    )
    verdict = "passed" if outcome.passed else f"failed: {outcome.cause}"
    ax.set_title(f"The pass, tracker '{tracker}' — {verdict}", fontsize=10)
    handles, _ = ax.get_legend_handles_labels()
    handles += [
        Patch(fc="sienna", ec="k", alpha=0.7, label="wall"),
        Patch(fc="tab:blue", ec="0.3", alpha=0.3, label="bodies around the crossing"),
        Patch(fc="tab:blue", ec="k", alpha=0.9, label="each body at its closest approach"),
        Line2D([], [], color="m", lw=1.5, marker="o", ms=4, label="least clearance"),
    ]
    ax.legend(handles=handles, loc="upper left", fontsize=8)
    ax.grid(alpha=0.3)
    return fig
