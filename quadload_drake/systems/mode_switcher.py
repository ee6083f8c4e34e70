"""The three stages of the window pass (paper §IV-C), with an abort, as the outer loop's reference.

    stage 1  hover at the start point y_0 and the cruise altitude, until t_start;
    stage 2  track the plan: (y_r, ẏ_r, ÿ_r) = plan(τ), τ = t − t_start ∈ [0, t_F], with the
             tracker's feedback gains on the LOES state (y_Q, ẏ_Q, y_e, ẏ_e);
    stage 3  follow the load: the load's measured (y_P, ẏ_P) become the quad's (y_r, ẏ_r), until
             the quad is ``pass_margin_m`` past the wall;
    stage 4  hover ``hover_beyond_m`` beyond the wall;
    stage 0  abort: in stage 2 the tracking error exceeded ``abort_tracking_m``, or the LOES
             predicts y_e(t_F) off the plan by more than ``abort_terminal_m`` (checked until
             ``abort_commit_s`` before t_F); hover before the wall.
The prediction is exact for the LOES under the plan's input: e(t_F) = e^{A(t_F − τ)} e(τ) for the
error e = x̂ − x_plan (Eq 9), whose load block is the damped oscillator ÿ_e + 2ζω_n ẏ_e + ω_n² y_e
= 0. The stage is state (flags set by a periodic update), logged.
"""

import cmath
import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

__all__ = ["ModeSwitcher", "free_swing", "ABORT", "HOVER", "SWING", "FOLLOW", "PASSED"]

ABORT, HOVER, SWING, FOLLOW, PASSED = 0, 1, 2, 3, 4


def free_swing(wn, zeta, y_e, yd_e, t):
    """y_e(t) of ÿ_e + 2ζω_n ẏ_e + ω_n² y_e = 0 from (y_e, ẏ_e): the first row of e^{At} on the
    LOES's load block (complex ω_d covers ζ ≥ 1; the result is real)."""
    sigma = zeta * wn
    wd = cmath.sqrt(wn * wn * (1.0 - zeta * zeta)) or 1e-12
    c, s = cmath.cos(wd * t), cmath.sin(wd * t)
    return (math.exp(-sigma * t) * ((c + sigma / wd * s) * y_e + s / wd * yd_e)).real


class ModeSwitcher(LeafSystem):
    """Input ``estimate`` (8); outputs ``reference`` (y_r, ẏ_r, ÿ_r, z_r) and ``feedback``
    (k_y, k_ẏ, k_e, k_ė, y_e_r, ẏ_e_r) for :class:`PositionPD`, and ``stage``.

    ``plan`` offers ``reference(τ)``, ``y_e_pred(τ)``, ``tf`` and LOES states (``loes_state``);
    ``gains(τ)`` gives the stage-2 feedback gains (k_y, k_ẏ, k_e, k_ė); ``loes`` predicts.
    """

    def __init__(self, world, plan, loes, gains, y0, z_cruise, lead=0.0):
        super().__init__()
        self._lead = lead
        m, w, k = world.mission, world.window, world.gains
        self._plan, self._gains, self._loes = plan, gains, loes
        self._t_start, self._tf = m.start, plan.tf
        self._y0, self._z = y0, z_cruise
        self._mission = m
        self._pd_gains = np.array([k.kp_y, k.kd_y, 0.0, 0.0, 0.0, 0.0])
        self._pass_y = w.wall_y + m.pass_margin_m
        self._beyond_y = w.wall_y + m.hover_beyond_m
        self._stop_y = w.wall_y - m.abort_stop_m
        self._estimate = self.DeclareVectorInputPort("estimate", 8)
        # flags: aborted, abort hover y, abort time, passed, pass time
        self._flags = self.DeclareDiscreteState(BasicVector([0.0, 0.0, np.nan, 0.0, np.nan]))
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / world.command_link.rate_hz, 0.0, self._update)
        deps = {self.time_ticket(), self.discrete_state_ticket(self._flags),
                self._estimate.ticket()}
        self.DeclareVectorOutputPort("reference", 4, self._calc_reference, deps)
        self.DeclareVectorOutputPort("feedback", 6, self._calc_feedback, deps)
        self.DeclareVectorOutputPort("stage", 1, self._calc_stage, deps)

    def stage(self, context):
        aborted, _, _, passed, _ = context.get_discrete_state(self._flags).value()
        t = context.get_time()
        if aborted:
            return ABORT
        if t < self._t_start:
            return HOVER
        if t < self._t_start + self._tf:
            return SWING
        return PASSED if passed else FOLLOW

    @staticmethod
    def loes_state(estimate):
        """(y_Q, ẏ_Q, y_e, ẏ_e) of Eq 9 from the motion-capture estimate."""
        y, _, y_p, _, yd, _, yd_p, _ = estimate
        return np.array([y, yd, y_p - y, yd_p - yd])

    def _plan_state(self, tau):
        y_r, yd_r, ydd_r = (float(v[0]) for v in self._plan.reference(tau))
        y_e, yd_e = (float(v[0]) for v in self._plan.loes_state(tau)[2:])
        return y_r, yd_r, ydd_r, y_e, yd_e

    def _update(self, context, discrete_state):
        flags = discrete_state.get_mutable_vector()
        stage = self.stage(context)
        x = self.loes_state(self._estimate.Eval(context))
        t = context.get_time()
        if stage == SWING and not flags.GetAtIndex(0):
            tau = t - self._t_start
            y_r, yd_r, _, y_e, yd_e = self._plan_state(tau)
            predicted = free_swing(self._loes.wn, self._loes.zeta, x[2] - y_e, x[3] - yd_e,
                                   self._tf - tau)
            checking = tau <= self._tf - self._mission.abort_commit_s
            if abs(x[0] - y_r) > self._mission.abort_tracking_m or (
                    checking and abs(predicted) > self._mission.abort_terminal_m):
                flags.SetAtIndex(0, 1.0)
                flags.SetAtIndex(1, min(x[0], self._stop_y))
                flags.SetAtIndex(2, t)
        elif stage == FOLLOW and x[0] > self._pass_y:
            flags.SetAtIndex(3, 1.0)
            flags.SetAtIndex(4, t)

    def _calc_reference(self, context, output):
        stage = self.stage(context)
        if stage == SWING:
            tau = context.get_time() - self._t_start
            y_r, yd_r, _, _, _ = self._plan_state(tau)
            ydd_r = float(self._plan.reference(tau + self._lead)[2][0])
            output.SetFromVector([y_r, yd_r, ydd_r, self._z])
        elif stage == FOLLOW:
            estimate = self._estimate.Eval(context)
            output.SetFromVector([estimate[2], estimate[6], 0.0, self._z])
        else:
            y = {HOVER: self._y0, PASSED: self._beyond_y,
                 ABORT: context.get_discrete_state(self._flags).GetAtIndex(1)}[stage]
            output.SetFromVector([y, 0.0, 0.0, self._z])

    def _calc_feedback(self, context, output):
        if self.stage(context) != SWING:
            output.SetFromVector(self._pd_gains)
            return
        tau = context.get_time() - self._t_start
        _, _, _, y_e, yd_e = self._plan_state(tau)
        output.SetFromVector([*self._gains(tau), y_e, yd_e])

    def _calc_stage(self, context, output):
        output.SetAtIndex(0, float(self.stage(context)))
