"""The terminal state x_F (and the cruise altitude) chosen from the window, not by hand.

The paper hand-picks x_F = (1.2 m, 2.0 m/s, 0.6 m, 0) (Eq 26); ``choose_terminal`` searches
x_F = (y_QF, ẏ_QF, y_eF, 0) — the load at the top of its swing at t_F — and the cruise altitude
z for the largest predicted clearance of quad, cable and load to the wall's edges.

How the passage is predicted (from the identified LOES and the measured geometry only):
  - until t_F the plan itself: the LOES plan's y_Q(t), y_e(t) (Eq 9, exact under its input);
  - after t_F stage III: the load swings on the nonlinear pendulum of Eq 7 with the LOES's
    (K, ω_n, ζ) and the cable's measured length, while the quad follows the load as the
    stage-III PD would with perfect tracking, ÿ_Q = K_p(y_P − y_Q) + K_d(ẏ_P − ẏ_Q) (clipped to
    the plan's |u| bound), at constant altitude, rolled by φ = −atan(ÿ_Q/g);
  - the clearances of the predicted bodies (``systems/clearance.py``) until the quad is past the
    wall; the candidate's score is the least of them, maximised over z (golden section, 1 mm).
The best-scoring candidates are planned in turn until one is feasible.
"""

import dataclasses
import math

import numpy as np
from scipy.integrate import solve_ivp

from quadload_drake.errors import InputError
from quadload_drake.systems.clearance import clearances

__all__ = ["TerminalChoice", "choose_terminal", "centred_altitude", "PAPER_XF"]

PAPER_XF = (1.2, 2.0, 0.6, 0.0)  # paper Eq 26
SWING_AMPLITUDES = (0.5, 0.55, 0.6, 0.65, 0.7)      # y_eF, m (up to the |y_e| ≤ 0.7 m bound)
APEX_OFFSETS = (-0.2, -0.1, -0.05, 0.0, 0.05, 0.1)  # load at apex relative to the wall, m
SPEEDS = (2.0, 2.5, 3.0)                            # ẏ_QF, m/s
ALTITUDE_SPAN = 0.25                                # m: z searched ± this around the centred one
TIME_STEP = 0.01                                    # s: prediction sampling


@dataclasses.dataclass(frozen=True)
class TerminalChoice:
    """The chosen x_F (LOES state), cruise altitude z (m) and predicted least clearance (m)."""
    xf: tuple
    z_cruise: float
    predicted_clearance_m: float
    candidates: int


def centred_altitude(world, y_e):
    """Cruise altitude (m) that centres the quad's top and the load's bottom in the gap for a
    load offset y_e (cable taut)."""
    z_e = math.sqrt(max(world.cable.length ** 2 - y_e ** 2, 0.0))
    w = world.window
    return (w.gap_bottom + 0.5 * w.gap_height
            + 0.5 * (z_e + world.load.radius - 0.5 * world.quadrotor.body_height))


def _plant_states(world, y_q, ydd_q, y_e, yd_q, yd_e, z):
    """Plant 10-vectors for predicted (y_Q, ÿ_Q, y_e, ẏ_Q, ẏ_e) at altitude z (taut cable)."""
    L = world.cable.length
    theta = np.arcsin(np.clip(y_e / L, -1.0, 1.0))
    x = np.zeros((y_q.size, 10))
    x[:, 0], x[:, 1], x[:, 2], x[:, 3], x[:, 4] = y_q, z, -np.arctan(ydd_q / world.gravity), theta, L
    x[:, 5], x[:, 8] = yd_q, yd_e / (L * np.cos(theta))
    return x


def _stage_three(world, loes, xf, u_max):
    """Predicted (t, y_Q, ÿ_Q, y_e, ẏ_Q, ẏ_e) after t_F (t from 0), until the quad is past."""
    L = world.cable.length
    kp, kd = world.gains.kp_y, world.gains.kd_y
    wn2, c = loes.wn ** 2, 2.0 * loes.zeta * loes.wn
    end_y = world.window.wall_y + world.mission.pass_margin_m

    def ydd(x):
        y, yd, th, thd = x
        y_p, yd_p = y + L * math.sin(th), yd + L * thd * math.cos(th)
        return min(max(kp * (y_p - y) + kd * (yd_p - yd), -u_max), u_max)

    def rhs(_, x):  # Eq 7 with the LOES's coefficients (planning/pendulum.py)
        y, yd, th, thd = x
        u = ydd(x)
        return [yd, u, thd, -wn2 * math.sin(th) - c * thd + loes.K * u * math.cos(th) / L]

    passed = lambda _, x: x[0] - end_y  # noqa: E731
    passed.terminal = True
    theta = math.asin(min(xf[2] / L, 1.0))
    x0 = [xf[0], xf[1], theta, xf[3] / (L * math.cos(theta))]
    sol = solve_ivp(rhs, (0.0, 2.0), x0, max_step=TIME_STEP, events=passed,
                    t_eval=np.arange(0.0, 2.0, TIME_STEP), rtol=1e-6, atol=1e-8)
    y, yd, th, thd = sol.y
    u = np.array([ydd(col) for col in sol.y.T])
    return sol.t, y, u, L * np.sin(th), yd, L * thd * np.cos(th)


def _predicted_states(world, loes, plan, xf):
    """Predicted (y_Q, ÿ_Q, y_e, ẏ_Q, ẏ_e) over the plan and stage III, where a body is near
    the wall (within 0.3 m along y of the quad's span or the load)."""
    t = np.arange(0.0, plan.tf, TIME_STEP)
    y_q, yd_q, y_e, yd_e = plan.loes_state(t)
    ydd_q = plan.reference(t)[2]
    _, y3, u3, e3, yd3, ed3 = _stage_three(world, loes, xf, plan.spec.u_max)
    y, ydd, e, yd, ed = (np.concatenate(pair) for pair in
                         ((y_q, y3), (ydd_q, u3), (y_e, e3), (yd_q, yd3), (yd_e, ed3)))
    reach = world.quadrotor.arm_length + 0.3
    near = ((np.minimum(y, y + e) - reach < world.window.wall_y)
            & (np.maximum(y, y + e) + reach > world.window.wall_y))
    return y[near], ydd[near], e[near], yd[near], ed[near]


def _least(world, predicted, z):
    return min((clearances(world, x).min() for x in _plant_states(world, *predicted, z)),
               default=math.inf)


def _best_altitude(world, loes, plan, xf, z_mid):
    """The altitude of the largest least clearance, by golden-section search: raising the system
    only widens its gap to the lower wall and narrows it to the upper, so the least clearance is
    unimodal in z. Returns (z, clearance)."""
    predicted = _predicted_states(world, loes, plan, xf)
    score = lambda z: _least(world, predicted, z)  # noqa: E731
    lo, hi = z_mid - ALTITUDE_SPAN, z_mid + ALTITUDE_SPAN
    ratio = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
    fa, fb = score(a), score(b)
    while hi - lo > 1e-3:
        if fa < fb:
            lo, a, fa = a, b, fb
            b = lo + ratio * (hi - lo)
            fb = score(b)
        else:
            hi, b, fb = b, a, fa
            a = hi - ratio * (hi - lo)
            fa = score(a)
    return (a, fa) if fa > fb else (b, fb)


def choose_terminal(world, loes, spec, plan_fn):
    """Search x_F and the cruise altitude for the largest predicted clearance.

    ``plan_fn(spec) -> plan`` plans (on the LOES: cheap) a candidate; infeasible ones raise
    :class:`InputError` and are skipped. Returns ``(choice, spec, plan)`` of the best.
    """
    w = world.window
    best, tried = None, 0
    for y_ef in SWING_AMPLITUDES:
        z_mid = centred_altitude(world, y_ef)  # quad top and load bottom centred, then ± around
        for offset in APEX_OFFSETS:
            for speed in SPEEDS:
                xf = (w.wall_y + offset - y_ef, speed, y_ef, 0.0)
                candidate = dataclasses.replace(spec, xf=list(xf))
                try:
                    plan = plan_fn(candidate)
                except InputError:
                    continue
                tried += 1
                z, score = _best_altitude(world, loes, plan, xf, z_mid)
                if best is None or score > best[0].predicted_clearance_m:
                    best = (TerminalChoice(xf, float(z), float(score), 0), candidate, plan)
    if best is None:
        raise InputError("no terminal state through the window is feasible for this LOES and spec")
    choice = dataclasses.replace(best[0], candidates=tried)
    return choice, best[1], best[2]
