"""The planar quadrotor carrying a cable-suspended load: a hybrid (taut/slack) Drake LeafSystem.

Sign convention (used everywhere in the package; SI units):
    y forward (towards the window), z up, both in m. Roll φ is positive about +x, so the thrust
    direction is b = (−sin φ, cos φ) in (y, z): a positive roll accelerates the quad towards −y
    (paper Eq 20: φ_des = −ÿ_des/g). The load's relative position is y_e = y_P − y_Q and
    z_e = z_Q − z_P (paper Fig 2). The cable angle θ is measured from the downward vertical,
    positive when the load is ahead (+y): (y_P, z_P) = (y_Q + r sin θ, z_Q − r cos θ).

State (10, continuous): q = (y_Q, z_Q, φ, θ, r) and q̇. While the cable is taut r = L and ṙ = 0
(the inextensible cable of paper assumption 2); while slack the load flies freely and r < L.
The hybrid plant keeps the mode as one discrete state (1 taut, 0 slack) switched by witness
functions: the tension reaching zero (taut → slack) and r reaching L (slack → taut, with an
impulsive cable jerk that conserves linear momentum, radial restitution e ∈ [0, 1]).

Dynamics (quad mass M, inertia J, load mass m, μ = mM/(m+M), e_r = (sin θ, −cos θ),
e_θ = (cos θ, sin θ)): the quad feels thrust F·b, gravity, linear drag −c(q̇ − w) and the cable
T·e_r; the load gravity, quadratic drag −½ρC_dA|ṗ − w|(ṗ − w) and −T·e_r. With
a0 = D_P/m − (F·b − c(q̇ − w))/M (gravity cancels in the relative acceleration):
    T   = μ (a0·e_r + r θ̇²)                 while taut (0 while slack)
    M q̈ = F·b − M g e_z − c(q̇ − w) + T e_r,    J φ̈ = τ
    r̈   = a0·e_r − T/μ + r θ̇²,   r θ̈ = a0·e_θ − 2 ṙ θ̇
This is the full coupled version of paper Eq 4–7 (the load's pull acts on the quad), with the
drag the paper says a first-principles model lacks. Wind w(t) is the world's gust along +y.

Design notes: docs/method.md#the-flight-diagram.
"""

import math

import numpy as np
import pydrake.math
from pydrake.autodiffutils import AutoDiffXd
from pydrake.common.containers import namedview
from pydrake.systems.framework import (
    BasicVector_,
    ContinuousStateIndex,
    LeafSystem_,
    UnrestrictedUpdateEvent_,
    WitnessFunctionDirection,
)
from pydrake.systems.scalar_conversion import TemplateSystem

__all__ = [
    "PlanarQuadrotorLoad",
    "PlanarQuadrotorLoad_",
    "STATE_NAMES",
    "TAUT",
    "SLACK",
    "PlantState",
    "hover_state",
    "gust_wind",
    "load_position",
    "swing_offset",
]

STATE_NAMES = ("y_Q", "z_Q", "phi", "theta", "r", "yd_Q", "zd_Q", "phid", "thetad", "rd")
# The state by name: ``PlantState(x).theta`` for one state, ``PlantState(log.T).theta`` for the
# column of a log (n × 10, rows = time).
PlantState = namedview("PlantState", STATE_NAMES)
TAUT, SLACK = 1.0, 0.0
_REST_SPEED = 1e-3  # m/s: a slower radial bounce is absorbed, so a bouncing cable cannot chatter.


def gust_wind(gust, t):
    """Horizontal wind speed (m/s) of a 1−cos gust at time t."""
    s = (t - gust.start) / gust.duration
    if gust.peak_speed == 0.0 or s <= 0.0 or s >= 1.0:
        return 0.0
    return 0.5 * gust.peak_speed * (1.0 - pydrake.math.cos(2.0 * math.pi * s))


def load_position(x, sin=np.sin, cos=np.cos):
    """The load's (y_P, z_P) = (y_Q + r sin θ, z_Q − r cos θ) at plant state ``x``: one state,
    or the rows of a log (n × 10). ``sin``, ``cos``: the scalar type's (AutoDiffXd inside the
    plant)."""
    s = PlantState(np.asarray(x).T)
    return s.y_Q + s.r * sin(s.theta), s.z_Q - s.r * cos(s.theta)


def swing_offset(x, sin=np.sin):
    """The load's offset y_e = y_P − y_Q = r sin θ (paper Fig 2) at plant state ``x`` (one state
    or the rows of a log)."""
    s = PlantState(np.asarray(x).T)
    return s.r * sin(s.theta)


def hover_state(world, y=None, z=None):
    """The 10-vector of the system hovering at (y, z) (default: the world's hover point)."""
    x = PlantState(np.zeros(len(STATE_NAMES)))
    x.y_Q = world.hover.y if y is None else y
    x.z_Q = world.hover.z if z is None else z
    x.r = world.cable.length
    return x[:]


@TemplateSystem.define("PlanarQuadrotorLoad_", T_list=(float, AutoDiffXd))
def PlanarQuadrotorLoad_(T):

    # Python floats take the math module (cheaper than the overloaded pydrake.math).
    sin, cos, sqrt = (
        (math.sin, math.cos, math.sqrt)
        if T is float
        else (pydrake.math.sin, pydrake.math.cos, pydrake.math.sqrt)
    )

    def state_of(context):
        """The continuous state as a list (floats read in place; AutoDiffXd must be copied)."""
        x = context.get_continuous_state_vector()
        return (x.get_value() if T is float else x.CopyToVector()).tolist()

    class Impl(LeafSystem_[T]):
        """Hybrid planar quadrotor–load plant (see the module docstring).

        Input ``thrust_torque`` = (F in N, τ in N·m). ``taut_only=True`` drops the mode and the
        witnesses (always taut): that variant has only continuous state, for ``Linearize`` and
        ``DirectCollocation``.
        """

        def _construct(self, world, taut_only=False, converter=None):
            LeafSystem_[T].__init__(self, converter=converter)
            self.world = world
            self.taut_only = taut_only
            q, ld, cb = world.quadrotor, world.load, world.cable
            self._M, self._J, self._m = q.mass, q.roll_inertia, ld.mass
            self._mu = ld.mass * q.mass / (ld.mass + q.mass)
            self._g, self._L, self._c_quad = world.gravity, cb.length, q.linear_drag
            self._k_load = 0.5 * ld.air_density * ld.drag_coefficient * ld.drag_area
            self._gust = world.gust
            self._still_air = world.gust.peak_speed == 0.0

            self._u = self.DeclareVectorInputPort("thrust_torque", 2)
            self.DeclareContinuousState(BasicVector_[T](hover_state(world)), 5, 5, 0)
            if not taut_only:
                self._mode = self.DeclareDiscreteState(np.array([TAUT]))
                self._slack_witness = self.MakeWitnessFunction(
                    "tension reaches zero",
                    WitnessFunctionDirection.kPositiveThenNonPositive,
                    self._tension_witness,
                    UnrestrictedUpdateEvent_[T](self._go_slack),
                )
                self._taut_witness = self.MakeWitnessFunction(
                    "cable reaches its length",
                    WitnessFunctionDirection.kPositiveThenNonPositive,
                    self._length_witness,
                    UnrestrictedUpdateEvent_[T](self._go_taut),
                )
            x_ticket = {self.all_state_ticket()}
            xu_ticket = {self.all_state_ticket(), self.all_input_ports_ticket(), self.time_ticket()}
            # The state and the mode are copied out by Drake itself (no Python call per read).
            self.DeclareStateOutputPort("state", ContinuousStateIndex(0))
            self.DeclareVectorOutputPort("positions", 4, self._calc_positions, x_ticket)
            self.DeclareVectorOutputPort("attitude", 2, self._calc_attitude, x_ticket)
            self.DeclareVectorOutputPort("y_e", 1, self._calc_y_e, x_ticket)
            self.DeclareVectorOutputPort("tension", 1, self._calc_tension, xu_ticket)
            if taut_only:
                self.DeclareVectorOutputPort("cable_mode", 1, self._calc_mode, x_ticket)
            else:
                self.DeclareStateOutputPort("cable_mode", self._mode)
            self.DeclareVectorOutputPort("energy", 1, self._calc_energy, x_ticket)
            self.DeclareVectorOutputPort("actuator_power", 1, self._calc_power, xu_ticket)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.world, other.taut_only, converter=converter)

        # --- physics -------------------------------------------------------------------------
        def mode(self, context):
            """1.0 (taut) or 0.0 (slack)."""
            if self.taut_only:
                return TAUT
            return context.get_discrete_state_vector().GetAtIndex(0)  # (the only group)

        def _accelerations(self, context, x, taut):
            """(ÿ_Q, z̈_Q, φ̈, θ̈, r̈) and the tension T for state x."""
            y, z, phi, th, r, yd, zd, phid, thd, rd = x
            F, tau = self._u.Eval(context).tolist()
            wind = 0.0 if self._still_air else gust_wind(self._gust, context.get_time())
            s, c = sin(th), cos(th)
            by, bz = -sin(phi), cos(phi)
            # Load velocity and its quadratic drag, relative to the air.
            vpy = yd + rd * s + r * thd * c - wind
            vpz = zd - rd * c + r * thd * s
            speed2 = vpy * vpy + vpz * vpz
            k = self._k_load * sqrt(speed2) if speed2 > 0.0 else 0.0 * speed2
            # Non-gravity, non-cable forces on the quad.
            fqy = F * by - self._c_quad * (yd - wind)
            fqz = F * bz - self._c_quad * zd
            a0y = -k * vpy / self._m - fqy / self._M
            a0z = -k * vpz / self._m - fqz / self._M
            a0r = a0y * s - a0z * c
            a0t = a0y * c + a0z * s
            T = self._mu * (a0r + r * thd * thd) if taut else 0.0 * a0r
            ydd = (fqy + T * s) / self._M
            zdd = (fqz - T * c) / self._M - self._g
            rdd = a0r - T / self._mu + r * thd * thd
            thdd = (a0t - 2.0 * rd * thd) / r
            return [ydd, zdd, tau / self._J, thdd, rdd], T

        def DoCalcTimeDerivatives(self, context, derivatives):
            # Evaluated afresh by the derivatives, the tension witness and the tension output:
            # a cache entry shared by them costs more than the evaluation.
            x = state_of(context)
            taut = self.taut_only or context.get_discrete_state_vector().GetAtIndex(0) == TAUT
            derivatives.SetFromVector(x[5:] + self._accelerations(context, x, taut)[0])

        def tension(self, context):
            """Cable tension (N); 0 while slack."""
            return self._accelerations(context, state_of(context), self.mode(context) == TAUT)[1]

        # --- hybrid mode switching (witness functions) ------------------------------------------
        def DoGetWitnessFunctions(self, context):
            if self.taut_only:
                return []
            return [self._slack_witness if self.mode(context) == TAUT else self._taut_witness]

        def _tension_witness(self, context):
            # (watched in the taut mode only: DoGetWitnessFunctions)
            return self._accelerations(context, state_of(context), True)[1]

        def _length_witness(self, context):
            return self._L - context.get_continuous_state_vector().GetAtIndex(4)

        def _go_slack(self, context, event, state):
            state.get_mutable_discrete_state(self._mode).SetAtIndex(0, SLACK)

        def cable_jerk(self, x):
            """The state just after the cable snaps taut at state ``x`` (a 10-vector, changed in
            place and returned): inelastic, radial relative speed ṙ → −e·ṙ, momentum conserved."""
            rd, th = x[9], x[3]
            bounce = self.world.cable.restitution * rd
            new_rd = -bounce if bounce > _REST_SPEED else 0.0 * rd
            impulse = self._mu * (rd - new_rd)  # along e_r on the quad, −e_r on the load
            x[5] += impulse * sin(th) / self._M
            x[6] -= impulse * cos(th) / self._M
            x[4], x[9] = self._L, new_rd
            return x

        def _go_taut(self, context, event, state):
            """The cable jerk (``cable_jerk``); taut if the cable then pulls."""
            x = self.cable_jerk(context.get_continuous_state_vector().CopyToVector())
            new_rd = x[9]
            state.get_mutable_continuous_state().SetFromVector(x)
            if new_rd == 0.0:
                # Taut only if the cable would pull (otherwise the load keeps moving inwards).
                acc, T = self._accelerations(context, x, True)
                if T > 0.0:
                    state.get_mutable_discrete_state(self._mode).SetAtIndex(0, TAUT)

        # --- outputs -------------------------------------------------------------------------
        def load_position(self, x):
            return load_position(x, sin, cos)

        def _calc_positions(self, context, output):
            y, z, _, th, r = state_of(context)[:5]
            output.SetFromVector([y, z, y + r * sin(th), z - r * cos(th)])  # (load_position)

        def _calc_attitude(self, context, output):
            x = context.get_continuous_state_vector()
            output.SetFromVector([x.GetAtIndex(2), x.GetAtIndex(7)])

        def _calc_y_e(self, context, output):
            x = context.get_continuous_state_vector().CopyToVector()
            output.SetAtIndex(0, swing_offset(x, sin))

        def _calc_tension(self, context, output):
            output.SetAtIndex(0, self.tension(context))

        def _calc_mode(self, context, output):
            output.SetAtIndex(0, TAUT)

        def energy(self, x):
            """Total mechanical energy (J), ground at z = 0."""
            y, z, phi, th, r, yd, zd, phid, thd, rd = x
            vpy = yd + rd * sin(th) + r * thd * cos(th)
            vpz = zd - rd * cos(th) + r * thd * sin(th)
            kinetic = 0.5 * (
                self._M * (yd * yd + zd * zd)
                + self._J * phid * phid
                + self._m * (vpy * vpy + vpz * vpz)
            )
            zp = z - r * cos(th)
            return kinetic + self._g * (self._M * z + self._m * zp)

        def _calc_energy(self, context, output):
            output.SetAtIndex(0, self.energy(context.get_continuous_state_vector().CopyToVector()))

        def _calc_power(self, context, output):
            """Power of thrust and roll torque, F·b·q̇ + τ φ̇ (W)."""
            x = context.get_continuous_state_vector().CopyToVector()
            F, tau = self._u.Eval(context)
            output.SetAtIndex(0, F * (-sin(x[2]) * x[5] + cos(x[2]) * x[6]) + tau * x[7])

    return Impl


PlanarQuadrotorLoad = PlanarQuadrotorLoad_[None]
