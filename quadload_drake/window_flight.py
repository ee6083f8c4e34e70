"""The window pass (paper §IV-B/C): the three-stage flight on the hybrid plant, and its trackers.

Trackers (stage II's outer loop; the same Eq 18 PD in stages I and III):
    paper        the PD of Eq 18–20 as the paper flew it;
    feedforward  the PD, with the cable's pull cancelled in the thrust (``PositionPD``);
    tvlqr        feed-forward, and feedback on the swing itself: a finite-horizon LQR about the
                 plan on the identified LOES (Drake ``FiniteHorizonLinearQuadraticRegulator``),
                 ÿ_des = ÿ_plan − K(τ)(x̂ − x_plan), x = (y_Q, ẏ_Q, y_e, ẏ_e).
"""

import numpy as np
from pydrake.systems.controllers import (
    FiniteHorizonLinearQuadraticRegulator, FiniteHorizonLinearQuadraticRegulatorOptions,
)
from pydrake.systems.framework import DiagramBuilder

from quadload_drake.flights import add_vehicle, log_port, simulate
from quadload_drake.systems.clearance import ClearanceMonitor
from quadload_drake.systems.mode_switcher import ModeSwitcher
from quadload_drake.systems.plant import hover_state
from quadload_drake.world import as_scenario

__all__ = ["TRACKERS", "tracker_gains", "build_window_flight", "fly_window", "flight_duration"]

TRACKERS = ("paper", "feedforward", "tvlqr")
# LQR weights on (y_Q, ẏ_Q, y_e, ẏ_e) and ÿ_Q: position weight as the PD's K_p² (so the LQR's
# position loop matches Eq 18's), the swing weighted to correct a 5 cm load error about as hard
# as a 5 cm position error; the terminal weight pins x_F.
LQR_Q = np.diag([81.0, 0.0, 40.0, 4.0])
LQR_QF = np.diag([100.0, 10.0, 400.0, 40.0])
LQR_R = np.array([[1.0]])


def tracker_gains(world, loes, tf, tracker):
    """Stage-II feedback gains τ ↦ (k_y, k_ẏ, k_e, k_ė) of the tracker."""
    if tracker not in TRACKERS:
        raise ValueError(f"unknown tracker {tracker!r}")
    k = world.gains
    if tracker != "tvlqr":
        constant = (k.kp_y, k.kd_y, 0.0, 0.0)
        return lambda tau: constant
    system = loes.linear_system()
    context = system.CreateDefaultContext()
    system.get_input_port().FixValue(context, [0.0])
    options = FiniteHorizonLinearQuadraticRegulatorOptions()
    options.Qf = LQR_QF
    result = FiniteHorizonLinearQuadraticRegulator(system, context, 0.0, tf, LQR_Q, LQR_R, options)
    K = result.K
    return lambda tau: K.value(min(max(tau, 0.0), tf))[0]


def actuation_latency(world):
    """Seconds from an outer-loop command to the acceleration it asks for: half a command
    period, the link delay, the onboard loop's lag 2ζ/ω and the rotor lag. The feed-forward
    ÿ_r of the non-paper trackers is taken this far ahead in the plan."""
    a = world.attitude_loop
    return (0.5 / world.command_link.rate_hz + world.command_link.delay_s
            + 2.0 * a.damping_ratio / a.natural_frequency + a.motor_time_constant)


def flight_duration(world, plan):
    m = world.mission
    return m.start + plan.tf + 2.0 + m.settle


def build_window_flight(scenario, plan, loes, z_cruise, tracker=None):
    """The three-stage window flight flying ``plan`` (from hover at its y_0, at ``z_cruise``).

    The mode switcher and the tracker are the lab's (its window, its mission, its beliefs of
    the vehicle); the clearance monitor is the referee and watches the true wall.
    Returns ``(diagram, handles)``; handles add ``mode_switcher``, ``stage_log`` and the
    ``clearance`` monitor.
    """
    scenario = as_scenario(scenario)
    lab = scenario.lab
    tracker = tracker or lab.mission.tracker
    builder = DiagramBuilder()
    handles = add_vehicle(builder, scenario, cable_feedforward=tracker != "paper")
    y0 = float(plan.loes_state(0.0)[0][0])
    lead = 0.0 if tracker == "paper" else actuation_latency(lab)
    switcher = builder.AddNamedSystem("mode_switcher", ModeSwitcher(
        lab, plan, loes, tracker_gains(lab, loes, plan.tf, tracker), y0, z_cruise, lead))
    builder.Connect(handles.estimator.get_output_port(0), switcher.GetInputPort("estimate"))
    builder.Connect(switcher.GetOutputPort("reference"), handles.controller.GetInputPort("reference"))
    builder.Connect(switcher.GetOutputPort("feedback"), handles.controller.GetInputPort("feedback"))
    handles.reference = handles.mode_switcher = switcher
    handles.reference_log = log_port(builder, handles, switcher.GetOutputPort("reference"), "reference_log")
    handles.stage_log = log_port(builder, handles, switcher.GetOutputPort("stage"), "stage_log")
    handles.clearance = builder.AddNamedSystem("clearance", ClearanceMonitor(scenario.truth))
    builder.Connect(handles.plant.GetOutputPort("state"), handles.clearance.GetInputPort("state"))
    diagram = builder.Build()
    diagram.set_name("window_flight")
    return diagram, handles


def fly_window(scenario, plan, loes, z_cruise, tracker=None):
    """Build and fly the window pass; return its :class:`FlightRecord`."""
    diagram, handles = build_window_flight(scenario, plan, loes, z_cruise, tracker)
    y0 = float(plan.loes_state(0.0)[0][0])
    return simulate(diagram, handles, flight_duration(handles.lab, plan),
                    x0=hover_state(handles.world, y=y0, z=z_cruise))
