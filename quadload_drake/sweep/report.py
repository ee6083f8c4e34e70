"""A sweep's report: its summary table, its pictures and the files written at its end.

The pictures: the pass rate against the total delay, the least clearance per tracker, and the
least clearance against the draw it follows most closely (matplotlib's object API, no pyplot
state). The files: ``summary.json`` (the result without its records, which are in
``records.jsonl``), ``sweep.md`` (the table, the figures inline) and the figures' PNGs.

See docs/sweeps.md.
"""

import io
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from quadload_drake.common.outputs import json_text, write_all
from quadload_drake.sweep.runner import DRAW_LABELS, rank_correlations, wilson_interval

__all__ = [
    "summary_table",
    "pass_rate_by_delay_figure",
    "least_clearance_histogram",
    "clearance_vs_draw_figure",
    "sweep_figures_png",
    "sweep_markdown",
    "write_sweep_report",
    "FIGURES",
    "SUMMARY",
    "REPORT",
]

SUMMARY, REPORT = "summary.json", "sweep.md"

# file name -> (what it shows, for the report)
FIGURES = {
    "pass_rate_vs_delay.png": "pass rate against the total delay (link + capture latency), 95 % "
    "Wilson intervals",
    "least_clearance_hist.png": "least clearance per tracker, over the flights that reached the "
    "wall",
    "clearance_vs_draw.png": "least clearance against the draw it follows most closely (largest "
    "|Spearman rho|)",
}


def summary_table(result):
    """The per-tracker summary as lines of text (least clearance over the crossings, in cm)."""
    keys = ("min", "q05", "q25", "median", "q95")
    ran_on = result.get("executor", f"{result['jobs']} jobs")
    parts = result.get("parts", [])
    if len(parts) > 1:
        ran_on = (
            f"{len(parts)} parts ("
            + "; ".join(
                f"{p['trials_run']} trials on {p['executor']}, {p['wall_time_s']:.0f} s"
                for p in parts
            )
            + ")"
        )
    lines = [
        f"{result['trials']} trials, seed {result['seed']}, {ran_on}, "
        f"{result['wall_time_s']:.0f} s wall; pass = no contact, not aborted, every clearance "
        f">= {result['pass_clearance_m'] * 100:g} cm, at rest in the room beyond, swing settled",
        f"{'tracker':<12} {'passed':>9} {'95% CI':>9} {'refused':>7} {'aborted':>7} {'touched':>7} "
        f"{'crossed':>7} " + " ".join(f"{k:>6}" for k in keys) + "  (least clearance, cm)",
    ]
    for name, s in result["trackers"].items():
        c = s["least_clearance_m"]
        low, high = s["pass_rate_95ci"]
        quantiles = " ".join(f"{c[k] * 100:6.1f}" if c["crossings"] else f"{'-':>6}" for k in keys)
        lines.append(
            f"{name:<12} {s['passed']:>4}/{s['trials']:<4} {low * 100:3.0f}-{high * 100:3.0f} % "
            f"{s['refused']:>7} {s['aborted']:>7} {s['touched_wall']:>7} {c['crossings']:>7} "
            f"{quantiles}"
        )
    lines.append(
        "pass rate by total delay (link + capture latency): "
        + "; ".join(
            f"{name} "
            + ", ".join(
                f"{b['passed']}/{b['trials']} in {b['delay_s'][0] * 1e3:.0f}-"
                f"{b['delay_s'][1] * 1e3:.0f} ms"
                for b in s["by_total_delay"]
            )
            for name, s in result["trackers"].items()
        )
    )
    for name, s in result["trackers"].items():
        if s["causes"]:
            lines.append(
                f"{name} failures: " + "; ".join(f"{k} x{v}" for k, v in s["causes"].items())
            )
    return lines


def _bin_label(low, high):
    return (
        f"> {low * 1e3:.0f} ms" if not np.isfinite(high) else f"{low * 1e3:.0f}-{high * 1e3:.0f} ms"
    )


def pass_rate_by_delay_figure(result):
    """Per tracker, the pass rate in each total-delay bin of the summary, with its 95 % Wilson
    interval and the bin's trial count n; a bin without trials is left out. The legend sits
    beside the axes, clear of the error bars."""
    fig = Figure(figsize=(7.6, 4.0))
    ax = fig.add_subplot()
    trackers = result["trackers"]
    width = 0.6 / max(len(trackers), 1)
    for k, (name, s) in enumerate(trackers.items()):
        bins = [(i, b) for i, b in enumerate(s["by_total_delay"]) if b["trials"]]
        x = np.array([i for i, _ in bins]) + (k - (len(trackers) - 1) / 2) * width
        rate = np.array([b["passed"] / b["trials"] for _, b in bins])
        low, high = (
            np.array([wilson_interval(b["passed"], b["trials"]) for _, b in bins]).reshape(-1, 2).T
        )
        ax.errorbar(
            x,
            rate * 100,
            yerr=[(rate - low) * 100, (high - rate) * 100],
            fmt="o",
            capsize=3,
            label=name,
        )
    first = next(iter(trackers.values()))["by_total_delay"]
    ax.set_xticks(
        range(len(first)), [f"{_bin_label(*b['delay_s'])}\nn = {b['trials']}" for b in first]
    )
    ax.set_xlabel("total delay (link + capture latency); n trials per bin")
    ax.set_ylabel("pass rate (%)")
    ax.set_ylim(-5, 105)
    ax.set_title(
        f"pass rate by total delay, {result['trials']} trials (95 % Wilson intervals)", fontsize=10
    )
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def _least_clearances(records, tracker):
    return np.array(
        [
            r["trackers"][tracker]["least_clearance_m"]
            for r in records
            if "error" not in r and r["trackers"][tracker]["least_clearance_m"] is not None
        ]
    )


def _nothing_to_draw(fig, text):
    """A figure without axes that says why (no empty axes)."""
    fig.text(0.5, 0.5, text, ha="center", va="center")
    return fig


def least_clearance_histogram(result):
    """The least clearance (cm) of each tracker's flights that reached the wall, one histogram
    each on common bins, with the pass margin marked; whole flights on the count axis."""
    fig = Figure(figsize=(6.4, 4.0))
    least = {name: _least_clearances(result["records"], name) * 100 for name in result["trackers"]}
    values = np.concatenate([*least.values(), np.zeros(0)])
    if not values.size:
        return _nothing_to_draw(fig, f"no flight reached the wall in {result['trials']} trials")
    ax = fig.add_subplot()
    edges = np.histogram_bin_edges(values, bins=min(30, max(5, values.size // 4)))
    for name, v in least.items():
        ax.hist(v, bins=edges, histtype="step", linewidth=1.5, label=f"{name} ({v.size} crossed)")
    ax.axvline(
        result["pass_clearance_m"] * 100,
        color="k",
        linestyle="--",
        linewidth=1,
        label=f"pass margin {result['pass_clearance_m'] * 100:g} cm",
    )
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("least clearance (cm)")
    ax.set_ylabel("flights")
    ax.set_title(f"least clearance per tracker, {result['trials']} trials")
    ax.legend()
    fig.tight_layout()
    return fig


def clearance_vs_draw_figure(result):
    """One panel per tracker with three crossings or more: its least clearance against the draw
    of largest |Spearman rho| (named in the panel's title), over the flights that reached the
    wall; the trackers with fewer are named in the figure's title, not given an empty panel."""
    rhos = {name: rank_correlations(result["records"], name) for name in result["trackers"]}
    drawn = [name for name, rho in rhos.items() if rho]
    fewer = [name for name, rho in rhos.items() if not rho]
    left_out = (
        f"{', '.join(fewer)}: fewer than 3 crossings (or nothing varied), not drawn"
        if fewer
        else ""
    )
    fig = Figure(figsize=(4.0 * max(len(drawn), 1), 3.8 + 0.3 * bool(fewer and drawn)))
    if not drawn:
        return _nothing_to_draw(fig, left_out)
    axes = fig.subplots(1, len(drawn), squeeze=False)[0]
    for ax, name in zip(axes, drawn):
        rho = rhos[name]
        key = max(rho, key=lambda k: abs(rho[k]))
        crossed = [
            r
            for r in result["records"]
            if "error" not in r and r["trackers"][name]["least_clearance_m"] is not None
        ]
        ax.scatter(
            [r["draws"][key] for r in crossed],
            [r["trackers"][name]["least_clearance_m"] * 100 for r in crossed],
            s=12,
        )
        ax.axhline(result["pass_clearance_m"] * 100, color="k", linestyle="--", linewidth=1)
        ax.set_xlabel(f"{key} ({DRAW_LABELS.get(key, 'lab error')}, SI units)")
        ax.set_ylabel("least clearance (cm)")
        ax.set_title(
            f"{name}: follows {DRAW_LABELS.get(key, key)} most (rho = {rho[key]:+.2f})", fontsize=10
        )
    if left_out:
        fig.suptitle(left_out, fontsize=10)
    fig.tight_layout()
    return fig


def _png(fig):
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    return buffer.getvalue()


def sweep_figures_png(result):
    """The three figures of ``result`` (a :func:`~quadload_drake.sweep.runner.sweep` result) as
    ``{file name: PNG bytes}`` (names and captions in ``FIGURES``)."""
    return {
        "pass_rate_vs_delay.png": _png(pass_rate_by_delay_figure(result)),
        "least_clearance_hist.png": _png(least_clearance_histogram(result)),
        "clearance_vs_draw.png": _png(clearance_vs_draw_figure(result)),
    }


def sweep_markdown(result, figures):
    """``sweep.md``: what was swept, the summary table and the ``figures`` (file names) inline."""
    trackers = ", ".join(result["trackers"])
    lines = [
        f"# Sweep: {result['trials']} trials, seed {result['seed']}",
        "",
        f"Trackers {trackers}; the trials ran on {result.get('executor', 'a process pool')}. "
        "Each record is a line of `records.jsonl` (completion order); the summary is "
        f"`{SUMMARY}`; `quadload-drake sweep --resume` on this folder reruns only missing trials.",
        "",
        "```",
        *summary_table(result),
        "```",
        "",
    ]
    for name in figures:
        lines += [f"![{FIGURES[name]}]({name})", "", f"*{FIGURES[name]}.*", ""]
    return "\n".join(lines)


def write_sweep_report(folder, result):
    """Write ``summary.json``, ``sweep.md`` and the figures of ``result`` into ``folder``, all or
    none; returns the paths."""
    folder = Path(folder)
    figures = sweep_figures_png(result)
    summary = {k: v for k, v in result.items() if k != "records"}
    return write_all(
        {
            folder / SUMMARY: json_text(summary),
            folder / REPORT: sweep_markdown(result, figures),
            **{folder / name: png for name, png in figures.items()},
        }
    )
