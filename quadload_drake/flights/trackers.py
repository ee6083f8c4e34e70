"""The trackers of stage II and the stop's gains: what the window flight's mode switcher flies with.

    paper        the PD of Eq 18–20 as the paper flew it;
    feedforward  the PD with the cable's pull cancelled in the thrust (``PositionPD``);
    tvlqr        feed-forward and ÿ_des = ÿ_plan − K(τ)(x̂ − x_plan) on the LOES state (Drake's
                 ``FiniteHorizonLinearQuadraticRegulator`` about the plan on the identified LOES);
    replan       feed-forward and, at every command tick, the swing-up re-solved from the
                 estimate (predicted over the nominal latency and link delay) to the same x_F at
                 the same t_F (``planning.replan.SwingReplanner``).

Every tracker's numbers are the lab's: its gains, its delays, its identified LOES. Design notes:
docs/method.md#trackers.
"""

import dataclasses
import functools
import math

import numpy as np
from pydrake.systems.controllers import (
    FiniteHorizonLinearQuadraticRegulator,
    FiniteHorizonLinearQuadraticRegulatorOptions,
    LinearQuadraticRegulator,
)

from quadload_drake.common.errors import InputError
from quadload_drake.planning.replan import SwingReplanner
from quadload_drake.systems.mode_switcher import COMPUTE_OFFSET_S
from quadload_drake.systems.motion_capture import DELAY_TICK
from quadload_drake.world import TRACKERS

__all__ = [
    "Tracker",
    "tracker_named",
    "tvlqr_gains",
    "stop_gains",
    "ReplanTracker",
    "onboard_lag",
    "pipeline_timing",
    "actuation_latency",
]

# LQR weights on (y_Q, ẏ_Q, y_e, ẏ_e) and ÿ_Q: position weight as the PD's K_p² (so the LQR's
# position loop matches Eq 18's), the swing weighted to correct a 5 cm load error about as hard
# as a 5 cm position error; the terminal weight pins x_F.
LQR_Q = np.diag([81.0, 0.0, 40.0, 4.0])
LQR_QF = np.diag([100.0, 10.0, 400.0, 40.0])
LQR_R = np.array([[1.0]])


@dataclasses.dataclass(frozen=True)
class Tracker:
    """A stage-II tracker (module docstring), by its ``name`` (one of ``world.TRACKERS``), and
    what differs between them: whether the outer PD cancels the cable's pull
    (``cable_feedforward``), whether the feed-forward ÿ_r is taken ``actuation_latency`` ahead
    in the plan (``leads``), whether stage II's gains are the finite-horizon LQR's
    (``swing_feedback``), and whether it re-solves at every tick (``replans``:
    :class:`ReplanTracker`, the LQR's gains after its commit)."""

    name: str
    cable_feedforward: bool = True
    leads: bool = False
    swing_feedback: bool = False
    replans: bool = False

    @property
    def lqr(self):
        """Whether it flies (some of stage II) with the LQR's gains (``LQR_Q``, ``LQR_QF``)."""
        return self.swing_feedback or self.replans

    def lead(self, world):
        """How far ahead (s) in the plan the feed-forward ÿ_r is taken on ``world``."""
        return actuation_latency(world) if self.leads else 0.0

    def gains(self, world, loes, tf):
        """Stage-II feedback gains τ ↦ (k_y, k_ẏ, k_e, k_ė): Eq 18's PD on ``world``'s gains,
        or with ``swing_feedback`` the LQR's on ``loes`` over [0, ``tf``]."""
        if self.swing_feedback:
            return tvlqr_gains(loes, tf)
        k = world.gains
        constant = (k.kp_y, k.kd_y, 0.0, 0.0)
        return lambda tau: constant


_TRACKERS = {
    tracker.name: tracker
    for tracker in (
        Tracker("paper", cable_feedforward=False),
        Tracker("feedforward", leads=True),
        Tracker("tvlqr", leads=True, swing_feedback=True),
        Tracker("replan", replans=True),
    )
}


def tracker_named(name):
    """The :class:`Tracker` called ``name``; another name is an :class:`InputError`."""
    if name not in TRACKERS:
        raise InputError(f"unknown tracker {name!r} (choose from {', '.join(TRACKERS)})")
    return _TRACKERS[name]


def tvlqr_gains(loes, tf):
    """The ``tvlqr`` tracker's gains τ ↦ K(τ) on ``loes`` over [0, ``tf``] (held outside)."""
    K = _tvlqr_gains(loes, tf)
    return lambda tau: K.value(min(max(tau, 0.0), tf))[0]


@functools.lru_cache(maxsize=8)
def _tvlqr_gains(loes, tf):
    """K(t) of the finite-horizon LQR on the LOES over [0, t_F] (Drake's
    ``FiniteHorizonLinearQuadraticRegulator``), computed once per LOES and t_F: the rehearsal's
    replanning tracker and the tvlqr flights of a mission share it."""
    system = loes.linear_system()
    context = system.CreateDefaultContext()
    system.get_input_port().FixValue(context, [0.0])
    options = FiniteHorizonLinearQuadraticRegulatorOptions()
    options.Qf = LQR_QF
    return FiniteHorizonLinearQuadraticRegulator(system, context, 0.0, tf, LQR_Q, LQR_R, options).K


STOP_R = np.array([[4.0]])  # the stop's input weight: four times the tracker's, so that its loop
# stays damped (ζ ≥ 0.24 on the LOES with the onboard lag) up to 60 ms
# of delay, where R = 1 falls to ζ = 0.11


def stop_gains(loes):
    """Gains (k_y, k_ẏ, k_e, k_ė) of the stop and the hover after it, or after an abort: the
    infinite-horizon LQR on the identified LOES (weights LQR_Q, STOP_R), so that the load's swing
    (ζ ≈ 0.01 by itself) is damped by moving the quad (Drake ``LinearQuadraticRegulator``)."""
    K, _ = LinearQuadraticRegulator(loes.A, loes.B, LQR_Q, STOP_R)
    return K[0]


REPLAN_COMMIT_S = 2.0  # s: the last re-solve is this long before t_F; then its trajectory is
# tracked with the tvlqr gains (a shorter horizon meets x_F only with
# commands that swing from bound to bound, and not at all near the end)
REPLAN_FAILURES = 3  # consecutive failed re-solves before the commit: abort
BOUND_MARGIN = np.array([0.05, 0.2, 0.05, 0.2])  # the re-solve's state bounds: the plan's, this
# much wider (m, m/s), so that noise on a state the plan holds at a bound
# does not make the re-solve infeasible


@dataclasses.dataclass(frozen=True)
class _ReplanMemory:
    """What the replanning tracker remembers between ticks (the mode switcher's abstract state):
    the command sent at each tick (NaN: not yet), the last solution (commands, and the predicted
    states ξ at the grid points from its tick on) and its tick, and the count of consecutive failed
    re-solves."""

    sent: np.ndarray
    solution: np.ndarray = None
    states: np.ndarray = None
    solved_at: int = -1
    failures: int = 0

    def __deepcopy__(self, memo):
        return self  # immutable: ``update`` makes a new memory (and a new ``sent``) each tick


class ReplanTracker:
    """The ``replan`` tracker: a shrinking-horizon re-solve at every command tick.

    At tick k (τ = k·h + COMPUTE_OFFSET_S into stage II) the estimate is of the state ``age`` ago
    (``pipeline_timing``); the tracker predicts it forward to s_k = D + k·h, when this tick's
    command will act (D = ``lead``), through the commands already sent,
    with the actual acceleration a from its own lag model of them; then re-solves c_k, …, c_{N−1}
    to x_F at t_F and sends c_k. A failed re-solve keeps the last solution's command. For the
    last REPLAN_COMMIT_S the last solution is tracked: its commands, and the tvlqr gains on the
    error to its predicted states. ``update``, ``reference`` and ``feedback`` are called by the
    mode switcher.
    """

    def __init__(self, lab, plan, loes):
        self.period = 1.0 / lab.command_link.rate_hz
        self.age, self.lead = pipeline_timing(lab)
        self.lag = onboard_lag(lab)
        spec = plan.spec
        self.replanner = SwingReplanner(
            plan,
            loes,
            plan.pendulum_length,
            self.lag,
            period=self.period,
            lead_s=self.lead,
            u_max=0.9 * lab.gravity * math.tan(lab.quadrotor.tilt_max),
            x_min=np.array(spec.x_min) - BOUND_MARGIN,
            x_max=np.array(spec.x_max) + BOUND_MARGIN,
            xf=spec.xf,
            model="pendulum" if plan.model == "pendulum" else "loes",
        )
        self.commit_tick = int(math.floor((plan.tf - REPLAN_COMMIT_S - self.lead) / self.period))
        self.plan = plan
        self.gains = tvlqr_gains(loes, plan.tf)

    def initial_memory(self):
        return _ReplanMemory(sent=np.full(self.replanner.num_ticks, np.nan))

    def _tick(self, tau):
        """The command tick of swing-up time ``tau`` (its update is COMPUTE_OFFSET_S after it)."""
        return int(math.floor((tau - COMPUTE_OFFSET_S) / self.period + 1e-6))

    def _sent(self, memory, t):
        """The command acting at swing-up time t (0 before the first, hover)."""
        k = math.floor((t - self.lead) / self.period + 1e-9)
        return memory.sent[k] if 0 <= k < memory.sent.size and np.isfinite(memory.sent[k]) else 0.0

    def _acceleration(self, memory, t):
        """a(t) of the lag model under the commands sent (a = 0 in the hover before)."""
        a, decay = 0.0, math.exp(-self.period / self.lag)
        for k, c in enumerate(memory.sent.tolist()):  # (floats: numpy's scalars cost)
            s = self.lead + k * self.period
            if not math.isfinite(c) or s + self.period > t:
                c = c if math.isfinite(c) else 0.0
                return c + (a - c) * math.exp(-(t - s) / self.lag) if t > s else a
            a = c + (a - c) * decay
        return a

    def update(self, memory, tau, x):
        """Re-solve at the tick of ``tau`` from the LOES estimate ``x``; (memory, ok)."""
        k = self._tick(tau)
        n = self.replanner.num_ticks
        if k >= n:
            return memory, True
        solution, states = memory.solution, memory.states
        solved_at, failures = memory.solved_at, memory.failures
        if k <= self.commit_tick or solution is None:
            t_est = tau - self.age
            xi = np.r_[x, self._acceleration(memory, t_est)]
            try:
                xi = self.replanner.predict(
                    xi, t_est, self.replanner.grid[k], lambda t: self._sent(memory, t)
                )
                result = self.replanner.solve(k, xi)
            except InputError:  # the estimate beyond the model (|y_e| ≥ L): a failed re-solve
                result = None
            if result is not None and result.success:
                solution, states, solved_at, failures = result.commands, result.states, k, 0
            else:
                failures += 1
        if solution is not None and 0 <= k - solved_at < solution.size:
            command = float(solution[k - solved_at])
        else:
            command = self.replanner.nominal_command(k)
        sent = memory.sent.copy()
        sent[k] = command
        memory = _ReplanMemory(sent, solution, states, solved_at, failures)
        return memory, failures < REPLAN_FAILURES

    def _committed(self, memory, tau):
        return memory.states is not None and self._tick(tau) > self.commit_tick

    def _predicted(self, memory, tau):
        """The last solution's (y_Q, ẏ_Q, y_e, ẏ_e) at the time the estimate of ``tau`` is of."""
        times = self.replanner.grid[memory.solved_at :]
        return np.array(
            [np.interp(tau - self.age, times, column) for column in memory.states[:, :4].T]
        )

    def reference(self, memory, tau):
        """(y_r, ẏ_r, ÿ_r): the last command sent (hover before the first) and the position and
        velocity it is tracked about (after the commit; the plan's before, where no gain acts)."""
        k = min(self._tick(tau), memory.sent.size - 1)
        while k >= 0 and not math.isfinite(memory.sent[k]):  # the last command sent
            k -= 1
        command = float(memory.sent[k]) if k >= 0 else 0.0
        if self._committed(memory, tau):
            y_r, yd_r = self._predicted(memory, tau)[:2]
        else:
            y_r, yd_r = (float(v[0]) for v in self.plan.reference(tau)[:2])
        return y_r, yd_r, command

    def feedback(self, memory, tau):
        """(k_y, k_ẏ, k_e, k_ė, y_e_r, ẏ_e_r) for the outer PD: none while re-solving (the
        command is the whole law), the tvlqr gains about the last solution after the commit."""
        if not self._committed(memory, tau):
            return np.zeros(6)
        return np.r_[self.gains(tau), self._predicted(memory, tau)[2:]]


def onboard_lag(world):
    """The onboard roll loop's and the rotors' lag as one first-order time constant (s):
    2ζ/ω of the attitude loop plus the motor time constant."""
    a = world.attitude_loop
    return 2.0 * a.damping_ratio / a.natural_frequency + a.motor_time_constant


def pipeline_timing(world):
    """(age, lead) of the desktop's pipeline (s), from its tick's capture frame.

    age: the estimate read at a tick is of the state this long before the tick: the capture
    latency, one frame (the latency line and the estimator read the hold's previous frame at
    the instant it updates) and COMPUTE_OFFSET_S. lead: the tick's command first acts this long
    after the tick: the link's sampling tick after COMMAND_OFFSET_S, its delay, and one tick
    more for the onboard loop, which reads the link's output at the instant it updates (one tick
    alone without a link delay)."""
    mc, link = world.motion_capture, world.command_link
    age = mc.latency_s + 1.0 / mc.rate_hz + COMPUTE_OFFSET_S
    ticks = round(link.delay_s / DELAY_TICK)
    lead = (ticks + 2) * DELAY_TICK if ticks else DELAY_TICK
    return age, lead


def actuation_latency(world):
    """Seconds from an outer-loop command to the acceleration it asks for: half a command
    period, the link delay, the onboard loop's lag 2ζ/ω and the rotor lag. The feed-forward
    ÿ_r of the non-paper trackers is taken this far ahead in the plan."""
    return 0.5 / world.command_link.rate_hz + world.command_link.delay_s + onboard_lag(world)
