"""The stages of the window pass (paper §IV-C), with an abort, as the outer loop's reference.

    stage 1  hover at the start point y_0 and the cruise altitude, until t_start;
    stage 2  track the plan, (y_r, ẏ_r, ÿ_r) = plan(t − t_start), with the tracker's feedback
             gains on the LOES state (y_Q, ẏ_Q, y_e, ẏ_e);
    stage 3  follow the load until quad and load are ``pass_margin_m`` past the wall's far face:
             its measured (y_P, ẏ_P) become the quad's (y_r, ẏ_r), the damping dropped once the
             load swings back; the altitude reference lowered by ``dive``; with ``slack``, begun
             one actuation latency before t_F by the planned slack phase;
    stage 4  the stop beyond the wall (``planning.terminal.plan_stop``), then hover;
    stage 0  abort: the tracking error beyond ``abort_tracking_m`` (not for a re-solving tracker),
             the LOES's y_e(t_F) off the plan by ``abort_terminal_m`` (until ``abort_commit_s``
             before t_F), or no re-solve to x_F; hover before the wall.

The prediction is the LOES (Eq 9) closed by the tracker's feedback: e = x̂ − x_plan obeys
ė = (A − B K(τ)) e, so y_e(t_F) − y_eF = r(τ)·e(τ) with the adjoint row dr/dτ = −r (A − BK),
r(t_F) = (0, 0, 1, 0), integrated once at construction. Stage and abort are discrete state set
by a periodic update at the command rate; the stop plan and a re-solve's memory are abstract
state. Everything here is the lab's: its window, mission and identified LOES.

The stages in full: docs/method.md#stages-iiv.
"""

import dataclasses
from enum import IntEnum

import numpy as np
from pydrake.common.containers import namedview
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem, NumericParameterIndex
from scipy.integrate import solve_ivp

from quadload_drake.geometry.passage import past_the_wall
from quadload_drake.systems.motion_capture import Estimate, estimated_loes_state

__all__ = [
    "ModeSwitcher",
    "terminal_sensitivity",
    "Stage",
    "Abort",
    "ABORT",
    "HOVER",
    "SWING",
    "FOLLOW",
    "PASSED",
    "ABORT_TRACKING",
    "ABORT_SWING",
    "ABORT_REPLAN",
    "COMPUTE_OFFSET_S",
    "SwitcherPlan",
]


class Stage(IntEnum):
    """The flight's stage (paper §IV-B), logged as its value."""

    ABORT = 0
    HOVER = 1
    SWING = 2
    FOLLOW = 3
    PASSED = 4


class Abort(IntEnum):
    """Why stage II aborted (NONE: it did not), kept as its value."""

    NONE = 0
    TRACKING = 1
    SWING = 2
    REPLAN = 3


ABORT, HOVER, SWING, FOLLOW, PASSED = (
    Stage.ABORT,
    Stage.HOVER,
    Stage.SWING,
    Stage.FOLLOW,
    Stage.PASSED,
)
ABORT_TRACKING, ABORT_SWING, ABORT_REPLAN = Abort.TRACKING, Abort.SWING, Abort.REPLAN
ADJOINT_RTOL, ADJOINT_ATOL = 1e-8, 1e-10  # the terminal sensitivity's integration (DOP853): rows
# within ~1e-8 of exact
COMPUTE_OFFSET_S = 0.001  # s: the desktop decides this long after a capture frame arrives; the
# outer PD sends its command after it (``PositionPD``), in the same tick


# The discrete state, by name: why stage 2 aborted (0: it did not), the y the abort hovers at and
# its time, whether quad and load are past the wall (0/1) and when they were, whether stage 3's
# slack phase was planned (0/1: tried, once; the plan itself, or None, is the memory's), whether
# stage 3's load has swung back (0/1).
Flags = namedview(
    "Flags",
    [
        "abort_reason",
        "abort_y",
        "abort_time",
        "passed",
        "pass_time",
        "slack_tried",
        "load_returning",
    ],
)
_ABORT_REASON, _PASSED = (
    Flags.get_fields().index("abort_reason"),
    Flags.get_fields().index("passed"),
)


@dataclasses.dataclass(frozen=True)
class _Memory:
    """Abstract state: the stop plan and its start time, a replanning tracker's memory, stage 3's
    slack phase and its start time."""

    stop: object = None
    stop_start: float = np.nan
    tracker: object = None
    slack: object = None
    slack_start: float = np.nan

    def __deepcopy__(self, memo):
        return self  # immutable (replaced, never changed): Drake clones abstract state by
        # deepcopy at every update, and a stop plan is costly to copy


def terminal_sensitivity(loes, gains, tf, period):
    """Rows r(τ_k), τ_k = k·period ≤ t_F, with y_e(t_F) − y_eF = r(τ_k)·e(τ_k) on the LOES closed
    by ``gains(τ)`` = K(τ): the adjoint of ė = (A − B K) e, integrated back from t_F
    (``scipy.integrate.solve_ivp``, error-controlled DOP853)."""
    A, B = loes.A, loes.B[:, 0]
    steps = int(round(tf / period))
    taus = np.arange(steps + 1) * (tf / steps)
    sol = solve_ivp(
        lambda tau, r: -r @ (A - np.outer(B, gains(tau))),
        (tf, 0.0),
        [0.0, 0.0, 1.0, 0.0],
        t_eval=taus[::-1],
        method="DOP853",
        rtol=ADJOINT_RTOL,
        atol=ADJOINT_ATOL,
    )
    return sol.y[:, ::-1].T


@dataclasses.dataclass(frozen=True)
class SwitcherPlan:
    """What the mode switcher flies: the mission's plan for stages 1–4.

    ``plan`` offers ``reference(τ)``, ``y_e_pred(τ)``, ``tf`` and LOES states (``loes_state``);
    ``loes`` predicts; ``gains(τ)`` gives the stage-2 feedback gains (k_y, k_ẏ, k_e, k_ė);
    stage 1 hovers at ``y0`` and every stage flies at ``z_cruise``; stage 2's feed-forward ÿ_r is
    the plan's ``lead`` s ahead; ``replanner`` (optional) re-solves stage 2 at each tick;
    ``stop_gains`` (k_y, k_ẏ, k_e, k_ė) hold the stop and an abort's hover, the swing damped
    (default: Eq 18's PD alone); ``stop_planner(entry)`` plans the stop from the LOES state as
    stage 4 begins (None: hover there at once); ``dive`` (m) lowers stage 3's altitude
    reference; ``slack_planner(estimate, τ)`` (optional) plans stage 3's slack phase
    (``planning.slack.SlackPhase`` or None) when ``slack``, stage 3 then beginning
    ``slack_lead`` s before t_F (the actuation latency: the slack is needed at the apex).
    """

    plan: object
    loes: object
    gains: object
    y0: float
    z_cruise: float
    lead: float = 0.0
    replanner: object = None
    stop_gains: object = None
    stop_planner: object = None
    dive: float = 0.0
    slack: bool = False
    slack_planner: object = None
    slack_lead: float = 0.0


class ModeSwitcher(LeafSystem):
    """Input ``estimate`` (8); outputs ``reference`` (y_r, ẏ_r, ÿ_r, z_r) and ``feedback``
    (k_y, k_ẏ, k_e, k_ė, y_e_r, ẏ_e_r) for :class:`PositionPD`, ``stage`` and ``abort`` (the
    abort's reason, 0 while none), flying ``flight`` (a :class:`SwitcherPlan`) in ``world``.

    Stage 3's ``dive`` and ``slack`` are numeric parameters (``flight``'s the default), so
    that one flight's context can be flown on with another stage 3: ``set_stage_three``.
    """

    def __init__(self, world, flight):
        super().__init__()
        plan, loes, gains, replanner = flight.plan, flight.loes, flight.gains, flight.replanner
        stop_gains, slack_planner = flight.stop_gains, flight.slack_planner
        self._stage_three = self.DeclareNumericParameter(
            BasicVector([float(flight.dive), float(flight.slack)])
        )
        self._lead = flight.lead
        m, w, k = world.mission, world.window, world.gains
        self._world = world
        self._stop_planner = flight.stop_planner or (lambda entry: None)
        self._slack_planner = slack_planner
        self._slack_lead = flight.slack_lead if slack_planner is not None else 0.0
        self._plan, self._gains = plan, gains
        self._replanner = replanner
        self._t_start, self._tf = m.start, plan.tf
        self._period = 1.0 / world.command_link.rate_hz
        self._sensitivity = (
            None
            if replanner is not None
            # (a replanner predicts itself)
            else terminal_sensitivity(loes, gains, plan.tf, self._period)
        )
        self._y0, self._z = flight.y0, flight.z_cruise
        self._mission = m
        self._pd_gains = np.array([k.kp_y, k.kd_y, 0.0, 0.0, 0.0, 0.0])
        self._returning_gains = np.array([k.kp_y, 0.0, 0.0, 0.0, 0.0, 0.0])  # (no damping)
        self._stop_gains = self._pd_gains[:4] if stop_gains is None else np.asarray(stop_gains)
        self._beyond_y = w.wall_y + m.hover_beyond_m
        self._stop_y = w.wall_y - m.abort_stop_m
        self._estimate = self.DeclareVectorInputPort("estimate", 8)
        flags = Flags(np.zeros(len(Flags.get_fields())))
        flags.abort_time = flags.pass_time = np.nan  # (no abort, not passed)
        self._flags = self.DeclareDiscreteState(BasicVector(flags[:]))
        self._memory = self.DeclareAbstractState(
            AbstractValue.Make(
                _Memory(tracker=None if replanner is None else replanner.initial_memory())
            )
        )
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._period, COMPUTE_OFFSET_S, self._update)
        deps = {
            self.time_ticket(),
            self.discrete_state_ticket(self._flags),
            self.abstract_state_ticket(self._memory),
            self._estimate.ticket(),
            self.numeric_parameter_ticket(NumericParameterIndex(self._stage_three)),
        }
        self.DeclareVectorOutputPort("reference", 4, self._calc_reference, deps)
        self.DeclareVectorOutputPort("feedback", 6, self._calc_feedback, deps)
        self.DeclareVectorOutputPort("stage", 1, self._calc_stage, deps)
        self.DeclareVectorOutputPort(
            "abort", 1, self._calc_abort, {self.discrete_state_ticket(self._flags)}
        )

    def set_stage_three(self, context, dive, slack=False):
        """Stage 3's dive (m) and slack phase (bool) in ``context`` (this system's)."""
        context.get_mutable_numeric_parameter(self._stage_three).SetFromVector([dive, float(slack)])

    def _dive_and_slack(self, context):
        dive, slack = context.get_numeric_parameter(self._stage_three).get_value()
        return dive, slack > 0.5

    def follow_start(self, slack):
        """When stage 3 begins (s): t_F after the swing-up's start, ``slack_lead`` sooner with a
        slack phase."""
        return self._t_start + self._tf - (self._slack_lead if slack else 0.0)

    def slack_window(self, context):
        """When stage 3's planned slack cable begins and ends (s), or None: none was planned."""
        memory = self._memory_of(context)
        if memory.slack is None:
            return None
        return memory.slack_start + memory.slack.onset, memory.slack_start + memory.slack.tf

    def abort_reason(self, context):
        """0, ABORT_TRACKING, ABORT_SWING or ABORT_REPLAN."""
        return int(self._flags_of(context).abort_reason)

    def stage(self, context):
        flags = context.get_discrete_state(self._flags)  # (by index: read at every output)
        t = context.get_time()
        if flags.GetAtIndex(_ABORT_REASON):
            return ABORT
        if t < self._t_start:
            return HOVER
        # (without a slack planner stage III begins at t_F either way: its flag is not read)
        slack = self._slack_lead != 0.0 and self._dive_and_slack(context)[1]
        if t < self.follow_start(slack):
            return SWING
        return PASSED if flags.GetAtIndex(_PASSED) else FOLLOW

    def _plan_state(self, tau):
        y_r, yd_r, ydd_r = (float(v[0]) for v in self._plan.reference(tau))
        y_e, yd_e = (float(v[0]) for v in self._plan.loes_state(tau)[2:])
        return y_r, yd_r, ydd_r, y_e, yd_e

    def _flags_of(self, context):
        return Flags(context.get_discrete_state(self._flags).value())

    def _memory_of(self, context):
        return context.get_abstract_state(self._memory).get_value()

    def _update(self, context, state):
        flags = Flags(state.get_mutable_discrete_state(self._flags).get_mutable_value())
        memory = self._memory_of(context)
        stage = self.stage(context)
        estimate = Estimate(self._estimate.Eval(context))
        x = estimated_loes_state(estimate[:])
        t = context.get_time()
        reason = 0
        if stage == SWING and not flags.abort_reason:
            tau = t - self._t_start
            y_r, yd_r, _, y_e, yd_e = self._plan_state(tau)
            checking = tau <= self._tf - self._mission.abort_commit_s
            if self._replanner is not None:
                tracker, ok = self._replanner.update(memory.tracker, tau, x)
                memory = dataclasses.replace(memory, tracker=tracker)
                reason = ABORT_REPLAN if checking and not ok else 0
            else:
                k = min(int(round(tau / self._period)), len(self._sensitivity) - 1)
                predicted = self._sensitivity[k] @ (x - (y_r, yd_r, y_e, yd_e))
                reason = (
                    ABORT_SWING
                    if checking and abs(predicted) > self._mission.abort_terminal_m
                    else 0
                )
            if self._replanner is None and abs(x[0] - y_r) > self._mission.abort_tracking_m:
                reason = ABORT_TRACKING  # (a replanning tracker leaves the plan on purpose)
            if reason:
                flags.abort_reason, flags.abort_y, flags.abort_time = (
                    reason,
                    min(x[0], self._stop_y),
                    t,
                )
        elif (
            stage == FOLLOW
            and self._slack_planner is not None
            and not flags.slack_tried
            and self._dive_and_slack(context)[1]
        ):
            flags.slack_tried = 1.0
            slack = self._slack_planner(estimate[:], t - self._t_start)
            if slack is not None:
                memory = dataclasses.replace(memory, slack=slack, slack_start=t)
        elif stage == FOLLOW and past_the_wall(self._world, estimate.y_Q, estimate.y_P):
            flags.passed, flags.pass_time = 1.0, t
            memory = dataclasses.replace(memory, stop=self._stop_planner(x), stop_start=t)
        elif stage == FOLLOW and estimate.yd_P <= 0.0 and not self._in_slack_phase(memory, t):
            flags.load_returning = 1.0
        state.get_mutable_abstract_state(self._memory).set_value(memory)

    def _calc_reference(self, context, output):
        stage = self.stage(context)
        t = context.get_time()
        if stage == SWING:
            tau = t - self._t_start
            if self._replanner is not None:
                y_r, yd_r, ydd_r = self._replanner.reference(self._memory_of(context).tracker, tau)
            else:
                y_r, yd_r, _, _, _ = self._plan_state(tau)
                ydd_r = float(self._plan.reference(tau + self._lead)[2][0])
            output.SetFromVector([y_r, yd_r, ydd_r, self._z])
        elif stage == FOLLOW:
            estimate = Estimate(self._estimate.Eval(context))
            dive, _ = self._dive_and_slack(context)
            memory = self._memory_of(context)
            if self._in_slack_phase(memory, t):  # closing in, cable slack
                tau = t - memory.slack_start
                offset, rate = memory.slack.offset(tau)
                output.SetFromVector(
                    [
                        estimate.y_P - offset,
                        estimate.yd_P - rate,
                        memory.slack.feedforward(tau),
                        self._z - dive,
                    ]
                )
                return
            output.SetFromVector([estimate.y_P, estimate.yd_P, 0.0, self._z - dive])
        elif stage == PASSED and self._memory_of(context).stop is not None:
            memory = self._memory_of(context)
            tau = t - memory.stop_start
            y_r, yd_r, ydd_r = (float(v[0]) for v in memory.stop.reference(tau))
            if tau > memory.stop.tf:  # at rest: hold the end point (the plan's last ÿ is not 0)
                ydd_r = 0.0
            output.SetFromVector([y_r, yd_r, ydd_r, self._z])
        else:
            y = {HOVER: self._y0, PASSED: self._beyond_y, ABORT: self._flags_of(context).abort_y}[
                stage
            ]
            output.SetFromVector([y, 0.0, 0.0, self._z])

    @staticmethod
    def _in_slack_phase(memory, t):
        return memory.slack is not None and t - memory.slack_start <= memory.slack.tf

    def _calc_feedback(self, context, output):
        stage = self.stage(context)
        if stage in (PASSED, ABORT):  # stop and hover with the swing damped
            memory = self._memory_of(context)
            y_e = yd_e = 0.0
            if stage == PASSED and memory.stop is not None:
                _, _, y_e, yd_e = (
                    float(v[0])
                    for v in memory.stop.loes_state(context.get_time() - memory.stop_start)
                )
            output.SetFromVector([*self._stop_gains, y_e, yd_e])
            return
        if stage != SWING:
            returning = stage == FOLLOW and self._flags_of(context).load_returning
            output.SetFromVector(self._returning_gains if returning else self._pd_gains)
            return
        tau = context.get_time() - self._t_start
        if self._replanner is not None:
            output.SetFromVector(self._replanner.feedback(self._memory_of(context).tracker, tau))
            return
        _, _, _, y_e, yd_e = self._plan_state(tau)
        output.SetFromVector([*self._gains(tau), y_e, yd_e])

    def _calc_stage(self, context, output):
        output.SetAtIndex(0, float(self.stage(context)))

    def _calc_abort(self, context, output):
        output.SetAtIndex(0, float(self.abort_reason(context)))
