"""Paper Fig 3 from a log and its identification: (a) y_r (when known) and y_Q, (b) ẏ_Q, (c) ÿ_Q,
(d) measured y_e and the y_e the identified LOES predicts."""

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after the backend is chosen)

from quadload_drake.identification import differentiate  # noqa: E402
from quadload_drake.identification.estimator import LoesEstimate  # noqa: E402
from quadload_drake.identification.logs import FlightLog  # noqa: E402

__all__ = ["identification_figure_png"]

DISPLAY_HALF_WIDTH_S = 0.25  # s: a wider Savitzky–Golay window, only to show ÿ_Q under the noise


def identification_figure_png(log: FlightLog, estimate: LoesEstimate) -> bytes:
    """The four panels of Fig 3 as PNG bytes (write them with ``write_bytes_atomically``)."""
    fs = log.rate_hz
    M = (log.n - estimate.N) // 2
    t = estimate.t
    fig, axes = plt.subplots(4, 1, sharex=True, figsize=(7.0, 8.0), constrained_layout=True)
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
        axes[2].plot(log.t[wide:log.n - wide], differentiate.derivative(log.y_Q, fs, wide, 2), "r",
                     lw=1.2, label=f"smoothed over {2 * DISPLAY_HALF_WIDTH_S:g} s (display)")
        axes[2].legend(loc="upper left")
    axes[2].set_ylabel(r"$\ddot y_Q$ (m/s$^2$)")
    axes[3].plot(t, estimate.y_e, "r", lw=1.0, label="measured")
    axes[3].plot(t, estimate.y_e_model, "b--", lw=1.0,
                 label=f"LOES K={estimate.K:.4g}, ω_n={estimate.wn:.4g}, ζ={estimate.zeta:.3g}")
    axes[3].set_ylabel("$y_e$ (m)")
    axes[3].set_xlabel("t (s)")
    axes[3].legend(loc="upper left")
    for label, ax in zip("abcd", axes):
        ax.set_title(f"({label})", loc="left", fontsize=9)
        ax.grid(alpha=0.3)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=100)
    plt.close(fig)
    return buffer.getvalue()
