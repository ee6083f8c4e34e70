"""The paper's projectile phase (§IV-C, stage III: "the tension of the cable becomes zero"):
a planned slack cable as stage III begins, the quad closing in behind the load.

With the cable taut its tension is T = μ(a0·e_r + L θ̇²) (``systems/plant.py``), so a slack cable
needs θ + ψ > 90° (ψ the thrust's forward lean). ``plan_slack_phase`` plans, from the estimate one
actuation latency before t_F, the quad's horizontal acceleration a (piecewise constant at the
command period, within ``SLACK_ACCEL_SHARE`` of g·tan φ_max, minimum ∫a²: one convex QP per onset
tried) that keeps the quad ``SLACK_MARGIN_M`` inside the cable's reach of the ballistic load,
|d| ≤ √((L − δ)² − h²) with d̈ = −a, ḧ = g, for ``mission.slack_phase_s``.

Design notes: docs/method.md#the-planned-slack-phase.
"""

import dataclasses
import math

import numpy as np
from pydrake.solvers import MathematicalProgram
from scipy.integrate import solve_ivp

from quadload_drake.planning.pendulum import swing_acceleration
from quadload_drake.planning.solvers import solver_for
from quadload_drake.systems.motion_capture import Estimate

__all__ = ["SlackPhase", "plan_slack_phase", "SLACK_MARGIN_M", "SLACK_ACCEL_SHARE"]

SLACK_MARGIN_M = 0.005  # m: the plan keeps the quad this far inside the cable's reach (within
# the tilt limit, a 60° apex allows ~5 mm for 0.1 s, 65° ~1 cm:
# docs/results/2026-12-16-slack-phase.md)
SLACK_ACCEL_SHARE = 1.0  # of g·tan φ_max: the whole tilt (the onboard loop clips the rest)
ONSET_SEARCH_S = 0.3  # s: the slack's onset is searched this far past the latency


@dataclasses.dataclass(frozen=True)
class SlackPhase:
    """The planned relative motion, τ from its start: the load ``offset`` (d, ḋ) ahead of the
    quad, the acceleration to command at τ (``feedforward``: it acts one actuation latency
    later), the cable slack over [onset, tf]."""

    times: np.ndarray  # (n,) s: where the offset is tabulated …
    offsets: np.ndarray  # (n, 2) m, m/s: … d and ḋ there
    accel: np.ndarray  # (k,) m/s²: the acceleration commanded on [k·period, (k+1)·period)
    period: float
    onset: float  # s: the cable is slack by SLACK_MARGIN_M from here …
    tf: float  # s: … to here

    def offset(self, tau):
        """(d, ḋ) at τ: where the quad is to be behind the load, and how fast that changes."""
        return (
            float(np.interp(tau, self.times, self.offsets[:, 0])),
            float(np.interp(tau, self.times, self.offsets[:, 1])),
        )

    def feedforward(self, tau):
        """The acceleration to command at τ (it acts one actuation latency later; 0 past the
        plan)."""
        k = int(tau // self.period)
        return float(self.accel[k]) if 0 <= k < len(self.accel) else 0.0


def _pulses(t, period, steps):
    """d's response at times ``t`` (m, m/s) to a unit acceleration on each [j, j+1)·period,
    integrated twice: (len(t), steps) for the offset and for its rate."""
    t = np.asarray(t, float)[:, None]
    starts = np.arange(steps)[None, :] * period
    before, after = np.clip(t - starts, 0.0, None), np.clip(t - starts - period, 0.0, None)
    return 0.5 * (before**2 - after**2), before - after


def _slack_accelerations(L, g, period, start, a_max, onset_steps, steps):
    """The minimum-∫a² accelerations keeping the quad SLACK_MARGIN_M inside the cable's reach of
    the ballistic load from ``onset_steps`` to ``steps`` periods, or None (infeasible)."""
    d0, dd0, h0, hd0 = start
    t = np.arange(onset_steps, steps + 0.25, 0.5) * period  # knots and half-knots
    h = h0 + hd0 * t + 0.5 * g * t * t
    if np.any(h >= L - SLACK_MARGIN_M):
        return None  # the load falls out of reach beneath the quad
    reach = np.sqrt((L - SLACK_MARGIN_M) ** 2 - h * h)
    free = d0 + dd0 * t
    prog = MathematicalProgram()
    a = prog.NewContinuousVariables(steps, "a")
    run, _ = _pulses(t, period, steps)
    prog.AddLinearConstraint(-run, -reach - free, reach - free, a)  # |d| ≤ reach
    prog.AddBoundingBoxConstraint(-a_max, a_max, a)
    prog.AddQuadraticCost(2.0 * period * np.eye(steps), np.zeros(steps), a, is_convex=True)
    solver, options = solver_for("clarabel")
    result = solver.Solve(prog, None, options[-1])
    return result.GetSolution(a) if result.is_success() else None


def plan_slack_phase(world, estimate, latency, accel_before=lambda s: 0.0):
    """The slack phase (``SlackPhase``) from the 8-vector ``estimate`` as stage III begins, or
    None when no onset within ``ONSET_SEARCH_S`` gives a cable slack for
    ``mission.slack_phase_s`` within the tilt limit. ``world`` is the lab's.

    Until the commands sent now act (``latency`` s) the quad accelerates by the commands already
    sent, ``accel_before(s)`` at s from now, and the load swings on the taut pendulum,
    L θ̈ = −g sin θ − ÿ_Q cos θ (Eq 7, ``pendulum.swing_acceleration``); from then on the
    accelerations are planned."""
    e = Estimate(estimate)
    L, g = world.cable.length, world.gravity
    period = 1.0 / world.command_link.rate_hz
    d, dd, h, hd = e.y_P - e.y_Q, e.yd_P - e.yd_Q, e.z_Q - e.z_P, e.zd_Q - e.zd_P
    theta, thetad = math.atan2(d, h), (dd * h - d * hd) / (d * d + h * h)
    wn = math.sqrt(g / L)  # Eq 7: K = −1, ω_n² = g/L, no damping

    def swing(s, x):
        return x[1], swing_acceleration(
            x[0], x[1], accel_before(s), L, wn, 0.0, -1.0, sin=math.sin, cos=math.cos
        )

    taut = solve_ivp(
        swing, (0.0, latency), (theta, thetad), dense_output=True, rtol=1e-9, atol=1e-12
    )
    th, thd = taut.y[:, -1]
    start = (L * math.sin(th), L * math.cos(th) * thd, L * math.cos(th), -L * math.sin(th) * thd)
    a_max = SLACK_ACCEL_SHARE * g * math.tan(world.quadrotor.tilt_max)
    length = int(math.ceil(world.mission.slack_phase_s / period - 1e-9))
    for onset in range(1, int(ONSET_SEARCH_S / period) + 1):
        accel = _slack_accelerations(L, g, period, start, a_max, onset, onset + length)
        if accel is not None:
            break
    else:
        return None
    before = np.linspace(0.0, latency, 8)
    th, thd = taut.sol(before)
    after = np.arange(0.0, len(accel) * period + 1e-12, 0.25 * period)
    run, rate = _pulses(after, period, len(accel))
    times = np.concatenate([before, latency + after[1:]])
    offsets = np.concatenate(
        [
            np.column_stack([L * np.sin(th), L * np.cos(th) * thd]),
            np.column_stack([start[0] + start[1] * after - run @ accel, start[1] - rate @ accel])[
                1:
            ],
        ]
    )
    return SlackPhase(
        times, offsets, accel, period, latency + onset * period, latency + (onset + length) * period
    )
