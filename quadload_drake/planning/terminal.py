"""The terminal state x_F (and the cruise altitude) chosen from the window, not by hand.

The paper hand-picks x_F = (1.2 m, 2.0 m/s, 0.6 m, 0) (Eq 26); ``choose_terminal`` searches
x_F = (y_QF, ẏ_QF, y_eF, 0), the load at the top of its swing at t_F, and the cruise altitude,
from the identified LOES and the lab's geometry only. Each candidate's passage is predicted (the
LOES plan until t_F, then an ideal stage III on the Eq 7 pendulum), scored by its least clearance
at the altitude that balances the gap's edges (``geometry/passage.py``), and kept only if its
stop (stage IV, ``plan_stop``: a minimum-∫ÿ² stop on the LOES) fits the room. The swing a plan
may ask for comes from the cable length (``swing_bound``), not Eq 27's |y_e| ≤ 0.7 m.

Design notes: docs/planning.md#x_f-from-the-window.
"""

import dataclasses
import heapq
import math

import numpy as np
from scipy.integrate import solve_ivp

from quadload_drake.common.errors import Infeasible, Refusal
from quadload_drake.geometry.clearance import BODIES, EDGES, clearance_table, wall_faces
from quadload_drake.geometry.passage import balancing_shift, beyond_the_wall, past_the_wall
from quadload_drake.planning.collocation import plan_swing
from quadload_drake.planning.pendulum import swing_acceleration, to_loes_state
from quadload_drake.planning.spec import SwingSpec

__all__ = [
    "TerminalChoice",
    "Passage",
    "choose_terminal",
    "centred_altitude",
    "swing_bound",
    "predict_passage",
    "stop_spec",
    "plan_stop",
    "stop_accel",
    "PAPER_XF",
    "SWING_LIMIT_RAD",
]

PAPER_XF = (1.2, 2.0, 0.6, 0.0)  # paper Eq 26
SWING_LIMIT_RAD = math.radians(65.0)  # the largest cable angle a plan may ask for: at rest
# there the cable still carries 42 % of the load's weight
SWING_FRACTIONS = (0.5, 0.6, 0.7, 0.8, math.sin(math.radians(60.0)), math.sin(SWING_LIMIT_RAD))
APEX_OFFSETS = (-0.2, -0.1, -0.05, 0.0, 0.05, 0.1)  # load at apex relative to the wall, m
SPEEDS = (2.0, 2.5, 3.0)  # ẏ_QF, m/s
ALTITUDE_SPAN = 0.25  # m: z searched ± this around the centred one
ALTITUDE_STEP = 0.05  # m: the move when only one edge is ever near
BALANCE_ROUNDS = 4  # altitude balancing rounds at most
TIME_STEP = 0.01  # s: prediction sampling
CLEARANCE_ENOUGH = 0.10  # m: of the candidates predicted to clear by
# this much, the gentlest (least ∫ÿ²) is flown
STOP_TIME = 3.0  # s: the stop's duration (1.5 pendulum periods)
STOP_ACCEL_SHARE = 0.8  # the stop plans with this share of g·tan φ_max
STOP_ROOM_MARGIN = 0.3  # m: the stop plan stays this far inside the room
STOP_LOAD_GIVES = (0.01, 0.02, 0.04, 0.08, 0.16)  # m: an in-flight stop's eased load bounds


@dataclasses.dataclass(frozen=True)
class TerminalChoice:
    """The chosen x_F (LOES state), cruise altitude z (m) and predicted least clearance (m), and
    how many candidate plans the search made."""

    xf: tuple
    z_cruise: float
    predicted_clearance_m: float
    candidates: int


def centred_altitude(world, y_e):
    """Cruise altitude (m) that centres the quad's top and the load's bottom in the gap for a
    load offset y_e (cable taut)."""
    z_e = math.sqrt(max(world.cable.length**2 - y_e**2, 0.0))
    w = world.window
    return (
        w.gap_bottom
        + 0.5 * w.gap_height
        + 0.5 * (z_e + world.load.radius - 0.5 * world.quadrotor.body_height)
    )


def swing_bound(length):
    """The largest load offset |y_e| (m) a plan may ask for with a cable of ``length``: the
    Eq 7 pendulum at SWING_LIMIT_RAD (exact at large angles, unlike the LOES)."""
    return length * math.sin(SWING_LIMIT_RAD)


def stop_accel(world, share=STOP_ACCEL_SHARE):
    """The acceleration (m/s²) a stop plans with: a share of the tilt-limited g·tan φ_max."""
    return share * world.gravity * math.tan(world.quadrotor.tilt_max)


def stop_spec(world, entry, margin=STOP_ROOM_MARGIN, share=STOP_ACCEL_SHARE, load_give=0.0):
    """The stop (stage IV) as a swing spec on the LOES: from ``entry`` (y_Q, ẏ_Q, y_e, ẏ_e) as
    quad and load are past the wall, to rest at wall_y + hover_beyond_m with the load still, in
    STOP_TIME, neither quad nor load back onto the wall (the load's centre may come ``load_give``
    m nearer its far face than its radius), staying ``margin`` inside ``mission.stop_room_m`` of
    that face, braking with ``share`` of the tilt-limited acceleration."""
    m, far = world.mission, wall_faces(world.window)[1]
    a = stop_accel(world, share)
    bound = swing_bound(world.cable.length)
    return SwingSpec(
        x0=[float(v) for v in entry],
        xf=[world.window.wall_y + m.hover_beyond_m, 0.0, 0.0, 0.0],
        x_min=[far + world.quadrotor.arm_length, -10.0, -bound, -10.0],
        x_max=[far + m.stop_room_m - margin, 10.0, bound, 10.0],
        u_min=-a,
        u_max=a,
        tf_min=STOP_TIME,
        tf_max=STOP_TIME,
        cable_length=world.cable.length,
        load_min=far + world.load.radius - load_give,
    )


def _plant_states(world, y_q, ydd_q, y_e, yd_q, yd_e, z):
    """Plant 10-vectors for predicted (y_Q, ÿ_Q, y_e, ẏ_Q, ẏ_e) at altitude z (taut cable)."""
    L = world.cable.length
    theta = np.arcsin(np.clip(y_e / L, -1.0, 1.0))
    x = np.zeros((y_q.size, 10))
    x[:, 0], x[:, 1], x[:, 2], x[:, 3], x[:, 4] = (
        y_q,
        z,
        -np.arctan(ydd_q / world.gravity),
        theta,
        L,
    )
    x[:, 5], x[:, 8] = yd_q, yd_e / (L * np.cos(theta))
    return x


def _stage_three(world, loes, xf, u_max):
    """Predicted (t, y_Q, ÿ_Q, y_e, ẏ_Q, ẏ_e) after t_F (t from 0), until quad and load are past
    the wall (``past_the_wall``; the last sample is then the stop's entry) or 2 s have gone."""
    L = world.cable.length
    kp, kd = world.gains.kp_y, world.gains.kd_y

    def ydd(x, returning):
        y, yd, th, thd = x
        y_p, yd_p = y + L * math.sin(th), yd + L * thd * math.cos(th)
        damping = 0.0 if returning else kd * (yd_p - yd)
        return min(max(kp * (y_p - y) + damping, -u_max), u_max)

    def rhs(x, returning):  # Eq 7 with the LOES's coefficients
        y, yd, th, thd = x
        u = ydd(x, returning)
        return [
            yd,
            u,
            thd,
            swing_acceleration(th, thd, u, L, loes.wn, loes.zeta, loes.K, math.sin, math.cos),
        ]

    def passed(_, x):
        return beyond_the_wall(world, x[0], x[0] + L * math.sin(x[2]))

    def swung_back(_, x):  # ẏ_P
        return x[1] + L * x[3] * math.cos(x[2])

    passed.terminal, passed.direction = True, 1
    swung_back.terminal, swung_back.direction = True, -1
    theta = math.asin(min(xf[2] / L, 1.0))
    t0, x0 = 0.0, [xf[0], xf[1], theta, xf[3] / (L * math.cos(theta))]
    returning = swung_back(t0, x0) <= 0.0
    times, columns, accels = [], [], []
    while True:  # following the load, then (once it swings back) closing on it undamped
        sol = solve_ivp(
            lambda _, x, returning=returning: rhs(x, returning),
            (t0, 2.0),
            x0,
            max_step=TIME_STEP,
            events=[passed] if returning else [passed, swung_back],
            t_eval=np.arange(t0, 2.0, TIME_STEP),
            rtol=1e-6,
            atol=1e-8,
        )
        t, states = sol.t, sol.y
        if sol.t_events[0].size:  # end on the event itself: the stop's entry state
            t = np.append(t, sol.t_events[0][0])
            states = np.column_stack([states, sol.y_events[0][0]])
        times.append(t)
        columns.append(states)
        accels.append([ydd(col, returning) for col in states.T])
        if returning or not sol.t_events[1].size:
            break
        t0, x0, returning = float(sol.t_events[1][0]), sol.y_events[1][0], True
    states = np.concatenate(columns, axis=1)
    y, yd, y_e, yd_e = to_loes_state(states, L)
    return np.concatenate(times), y, np.concatenate(accels), y_e, yd, yd_e


def _predicted_states(world, loes, plan, xf):
    """Predicted (y_Q, ÿ_Q, y_e, ẏ_Q, ẏ_e) over the plan and stage III, where a body is near
    the wall (within 0.3 m along y of the quad's span or the load), and the stop's entry state
    (y_Q, ẏ_Q, y_e, ẏ_e), or None if stage III does not get quad and load past the wall."""
    t = np.arange(0.0, plan.tf, TIME_STEP)
    y_q, yd_q, y_e, yd_e = plan.loes_state(t)
    ydd_q = plan.reference(t)[2]
    u_max = world.gravity * math.tan(world.quadrotor.tilt_max)  # the onboard loop's roll limit
    _, y3, u3, e3, yd3, ed3 = _stage_three(world, loes, xf, u_max)
    entry = (
        (y3[-1], yd3[-1], e3[-1], ed3[-1])
        if past_the_wall(world, y3[-1] + 1e-9, y3[-1] + e3[-1] + 1e-9)
        else None
    )
    y, ydd, e, yd, ed = (
        np.concatenate(pair)
        for pair in ((y_q, y3), (ydd_q, u3), (y_e, e3), (yd_q, yd3), (yd_e, ed3))
    )
    reach = world.quadrotor.arm_length + 0.3
    near = (np.minimum(y, y + e) - reach < world.window.wall_y) & (
        np.maximum(y, y + e) + reach > world.window.wall_y
    )
    return (y[near], ydd[near], e[near], yd[near], ed[near]), entry


@dataclasses.dataclass(frozen=True)
class Passage:
    """The lab's prediction of a pass at one altitude: the least clearance (m) and its body, the
    stop's entry state (y_Q, ẏ_Q, y_e, ẏ_e) or None, and the stop plan or None (it does not fit)."""

    least_clearance_m: float
    body: str
    entry: tuple
    stop: object


def _least(world, predicted, z):
    """(least clearance, body index) over the predicted states at altitude z."""
    d, _ = clearance_table(world, _plant_states(world, *predicted, z))
    if not d.size:
        return math.inf, 0
    i, body = np.unravel_index(int(np.argmin(d)), d.shape)
    return float(d[i, body]), int(body)


def _edge_least(world, states):
    """The least clearance (m) to the lower and to the upper edge over plant ``states``, each
    over the bodies while that edge is their nearest (inf: never)."""
    d, edge = clearance_table(world, states)
    return [float(np.min(d[edge == j], initial=math.inf)) for j in range(len(EDGES))]


def _best_altitude(world, predicted, z_mid):
    """The altitude (within ALTITUDE_SPAN of ``z_mid``) that equalises the least clearances to
    the gap's lower and upper edges (``balancing_shift``, repeated until it moves less than a
    millimetre), and that clearance. Returns (z, clearance)."""
    z = z_mid
    states = _plant_states(world, *predicted, z)
    for _ in range(BALANCE_ROUNDS):
        step = balancing_shift(*_edge_least(world, states), ALTITUDE_STEP)
        step = min(max(step, z_mid - ALTITUDE_SPAN - z), z_mid + ALTITUDE_SPAN - z)
        if abs(step) < 1e-3:
            break
        z += step
        states[:, 1] = z
    return z, min(_edge_least(world, states))


def plan_stop(world, loes, entry, in_flight=False):
    """The stop plan (``stop_spec``) from ``entry`` on the LOES, or None when it does not fit;
    Clarabel's optimum (not the closed form's, which moves a flight's stop by ~2 µm).

    ``in_flight``: the stop is needed now, so when the planned one does not fit, the whole room
    and the whole tilt-limited acceleration are tried, and then, if the load cannot be kept off
    the wall, the stop that lets it come nearest (the load's bound eased by STOP_LOAD_GIVES in
    turn: a stop that keeps braking forward, not a hover whose swing damping would pull the quad
    back towards the wall), before giving up (then the hover's gains brake as they can)."""
    if entry is None:
        return None
    whole = {"margin": 0.05, "share": 1.0}  # (the whole room, the whole braking)
    tries = [{}] + (
        [whole] + [{**whole, "load_give": give} for give in STOP_LOAD_GIVES] if in_flight else []
    )
    for relaxed in tries:
        try:
            # Clarabel's optimum, not the closed form's: the flights keep the stops they flew
            # (docs/results/2026-12-20-house-and-speed.md)
            return plan_swing(
                loes, stop_spec(world, entry, **relaxed), solver="clarabel", verify=False
            )
        except Infeasible:
            continue
    return None


def predict_passage(world, loes, plan, z):
    """The lab's prediction of flying ``plan`` at altitude ``z``: clearances through stage III
    and the stop (see the module docstring). ``world`` is the lab's."""
    xf = tuple(float(v[0]) for v in plan.loes_state(plan.tf))
    predicted, entry = _predicted_states(world, loes, plan, xf)
    least, body = _least(world, predicted, z)
    return Passage(least, BODIES[body], entry, plan_stop(world, loes, entry))


class _NotABound(Exception):
    """A plan came out cheaper than its ``cost_bound``."""


class _Candidates:
    """The search's terminal states ``(xf, spec, z_mid)``, each planned at most once
    (``plan_fn``; None: infeasible)."""

    def __init__(self, candidates, plan_fn):
        self.candidates, self.plan_fn, self.plans = candidates, plan_fn, {}

    def plan(self, index):
        if index not in self.plans:
            try:
                self.plans[index] = self.plan_fn(self.candidates[index][1])
            except Infeasible:
                self.plans[index] = None
        return self.plans[index]

    @property
    def planned(self):
        """The feasible plans made so far."""
        return sum(plan is not None for plan in self.plans.values())

    def by_cost(self, cost_bound=None):
        """``(plan, xf, spec, z_mid)`` of the feasible candidates in the order of a stable sort
        by ∫ÿ² (the gentlest first). With ``cost_bound(spec)`` ≤ the plan's cost, lazily: a
        best-first search plans a candidate only when its bound comes first, and yields a plan
        when its cost does (none left can be cheaper); :class:`_NotABound` if a plan is cheaper
        than its bound."""
        if cost_bound is None:
            ranked = sorted(
                (plan.cost, index)
                for index in range(len(self.candidates))
                if (plan := self.plan(index)) is not None
            )
            for _, index in ranked:
                yield (self.plans[index], *self.candidates[index])
            return
        heap = [
            (cost_bound(spec), index, False) for index, (_, spec, _) in enumerate(self.candidates)
        ]
        heapq.heapify(heap)
        while heap:
            key, index, exact = heapq.heappop(heap)
            plan = self.plan(index)
            if plan is None:
                continue
            if exact:
                yield (plan, *self.candidates[index])
            elif plan.cost < key:
                raise _NotABound
            else:
                heapq.heappush(heap, (plan.cost, index, True))


def choose_terminal(world, loes, spec, plan_fn, count=1, cost_bound=None):
    """Search x_F and the cruise altitude: rank the candidates whose stop fits, the gentlest of
    those predicted to clear by CLEARANCE_ENOUGH first, then by predicted clearance.

    ``plan_fn(spec) -> plan`` plans (on the LOES: cheap) a candidate; infeasible ones raise
    :class:`Infeasible` and are skipped (any other error, an unavailable solver say, is
    raised). Returns a list of up to ``count`` ``(choice, spec, plan)``, best first; raises
    :class:`Refusal` when no candidate gets through and stops in the room. The passages are
    predicted in order of ∫ÿ² and the search stops at the ``count``-th that clears by
    CLEARANCE_ENOUGH and stops: the ranking's head, found without predicting the rest.
    ``cost_bound(spec)``, a lower bound on a candidate plan's ∫ÿ² (the optimum with no bound
    active, say), spares the plans of candidates too costly to come before that head (the same
    order: were a plan cheaper than its bound, every candidate is planned and sorted).
    """
    w, L = world.window, world.cable.length
    terminals = []
    for fraction in SWING_FRACTIONS:
        y_ef = fraction * L
        if y_ef > swing_bound(L) + 1e-9:
            continue
        z_mid = centred_altitude(world, y_ef)  # quad top and load bottom centred, then ± around
        for offset in APEX_OFFSETS:
            for speed in SPEEDS:
                xf = (w.wall_y + offset - y_ef, speed, y_ef, 0.0)
                terminals.append((xf, dataclasses.replace(spec, xf=list(xf)), z_mid))
    candidates = _Candidates(terminals, plan_fn)
    try:
        return _ranked(world, loes, candidates, candidates.by_cost(cost_bound), count)
    except _NotABound:
        return _ranked(world, loes, candidates, candidates.by_cost(), count)


def _ranked(world, loes, candidates, by_cost, count):
    """``choose_terminal``'s ranking of the candidates ``by_cost``."""
    scored, chosen = [], []
    for plan, xf, candidate, z_mid in by_cost:
        predicted, entry = _predicted_states(world, loes, plan, xf)
        if entry is None:
            continue
        z, score = _best_altitude(world, predicted, z_mid)
        scored.append((score, xf, z, candidate, plan, entry))
        if score >= CLEARANCE_ENOUGH and plan_stop(world, loes, entry) is not None:
            chosen.append(
                (TerminalChoice(xf, float(z), float(score), candidates.planned), candidate, plan)
            )
            if len(chosen) == count:
                return chosen
    tried = candidates.planned  # (every candidate planned by now)
    # fewer than ``count`` clear by CLEARANCE_ENOUGH: those, then the largest predicted clearance
    scored.sort(key=lambda item: (-min(item[0], CLEARANCE_ENOUGH), item[4].cost))
    chosen = []
    for score, xf, z, candidate, plan, entry in scored:
        if plan_stop(world, loes, entry) is not None:
            chosen.append((TerminalChoice(xf, float(z), float(score), tried), candidate, plan))
            if len(chosen) == count:
                break
    if chosen:
        return chosen
    if not tried:
        raise Refusal(
            "no swing-up to the window can be planned within the bounds (every terminal "
            "state tried is infeasible for this LOES and spec)"
        )
    if not scored:
        raise Refusal(f"of {tried} planned swing-ups none gets quad and load past the wall")
    raise Refusal(
        f"of {tried} planned swing-ups, {len(scored)} get quad and load past the wall and "
        f"none of them can stop within {world.mission.stop_room_m:g} m of the wall's far "
        f"face at {stop_accel(world):.1f} m/s²"
    )
