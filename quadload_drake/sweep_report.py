"""A sweep's summary (``quadload_drake.sweep.sweep``) as lines of text, for people."""

__all__ = ["summary_table"]


def summary_table(result):
    """The per-tracker summary as lines of text (least clearance over the crossings, in cm)."""
    keys = ("min", "q05", "q25", "median", "q95")
    lines = [f"{result['trials']} trials, seed {result['seed']}, {result['jobs']} jobs, "
             f"{result['wall_time_s']:.0f} s wall; pass = no contact, not aborted, every clearance "
             f">= {result['pass_clearance_m'] * 100:g} cm, at rest in the room beyond, swing settled",
             f"{'tracker':<12} {'passed':>9} {'95% CI':>9} {'refused':>7} {'aborted':>7} {'touched':>7} "
             f"{'crossed':>7} " + " ".join(f"{k:>6}" for k in keys) + "  (least clearance, cm)"]
    for name, s in result["trackers"].items():
        c = s["least_clearance_m"]
        low, high = s["pass_rate_95ci"]
        quantiles = " ".join(f"{c[k] * 100:6.1f}" if c["crossings"] else f"{'-':>6}" for k in keys)
        lines.append(f"{name:<12} {s['passed']:>4}/{s['trials']:<4} {low * 100:3.0f}-{high * 100:3.0f} % "
                     f"{s['refused']:>7} {s['aborted']:>7} {s['touched_wall']:>7} {c['crossings']:>7} {quantiles}")
    lines.append("pass rate by total delay (link + capture latency): " + "; ".join(
        f"{name} " + ", ".join(f"{b['passed']}/{b['trials']} in {b['delay_s'][0] * 1e3:.0f}-"
                               f"{b['delay_s'][1] * 1e3:.0f} ms" for b in s["by_total_delay"])
        for name, s in result["trackers"].items()))
    for name, s in result["trackers"].items():
        if s["causes"]:
            lines.append(f"{name} failures: " + "; ".join(f"{k} x{v}" for k, v in s["causes"].items()))
    return lines
