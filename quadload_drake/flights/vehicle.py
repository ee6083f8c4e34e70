"""The closed-loop vehicle as a Drake diagram part, and how any flight of it is flown and logged.

The vehicle loop is: markers → motion capture → estimate → outer PD (Eq 18–20, link rate) →
command link delay → onboard attitude loop → plant (hybrid, with drag and gusts). A flight's
builder (``identification_flight.py``, ``window_flight.py``) adds the vehicle to its diagram
(``add_vehicle``), a reference for the outer PD, and returns ``(diagram, handles)``;
``simulate`` flies any of them from hover and returns a :class:`FlightRecord`.

Builders take a :class:`~quadload_drake.world.Scenario` (or a world the lab knows exactly): the
plant, the onboard loop, the markers' noise and latency and the link are built from its
``truth``; the estimator, the outer PD and everything else on the desktop from its ``lab``.

Design notes: docs/method.md#the-simulated-vehicle.
"""

import dataclasses
import math
import time

import numpy as np
from pydrake.common import RandomGenerator
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.primitives import (
    ConstantVectorSource,
    DiscreteTimeDelay,
    LinearSystem,
    LogVectorOutput,
    Multiplexer,
    VectorLogSink,
    ZeroOrderHold,
)

from quadload_drake.identification.logs import FlightLog
from quadload_drake.systems.attitude_loop import HummingbirdAttitudeLoop
from quadload_drake.systems.motion_capture import (
    add_delay,
    add_estimator,
    add_markers,
    hold_delay,
    start_estimate,
    start_markers,
)
from quadload_drake.systems.plant import PlanarQuadrotorLoad, PlantState, hover_state
from quadload_drake.systems.position_pd import PositionPD
from quadload_drake.world import World, as_scenario

__all__ = [
    "VehicleHandles",
    "VehicleHalf",
    "FlightRecord",
    "add_vehicle",
    "add_vehicle_half",
    "add_outer_loop",
    "vehicle_handles",
    "vehicle_parts",
    "add_log",
    "log_port",
    "connect_reference",
    "initialize",
    "start_vehicle",
    "simulate",
    "start_simulation",
    "configure",
    "end_time",
    "frames_of",
    "vehicle_record",
    "logged",
    "record_of",
]


@dataclasses.dataclass(kw_only=True)
class VehicleHandles:
    """Named subsystems and loggers of the vehicle in a flight diagram; ``world`` is the
    simulated truth and ``lab`` what the desktop side believes. ``add_vehicle`` makes them;
    ``connect_reference`` adds the reference's log; a flight's builder makes its own handles,
    these and its systems (``IdentificationFlightHandles``, ``WindowFlightHandles``), whose
    ``record_parts`` add what those systems leave to the flight's record."""

    world: World
    lab: World
    plant: PlanarQuadrotorLoad
    attitude_loop: HummingbirdAttitudeLoop
    controller: PositionPD
    mocap: ZeroOrderHold
    mocap_latency: DiscreteTimeDelay | None  # None: no capture latency
    link_delay: DiscreteTimeDelay | None  # None: no link delay
    estimator: LinearSystem
    markers_log: VectorLogSink
    state_log: VectorLogSink
    tension_log: VectorLogSink
    mode_log: VectorLogSink
    reference_log: VectorLogSink | None = None  # (y_r, ẏ_r, ÿ_r, z_r) at the capture rate

    def record_parts(self, context, data):
        """The :class:`FlightRecord` fields this flight's own systems fill (none here)."""
        return {}


def vehicle_parts(handles):
    """The fields of :class:`VehicleHandles` of ``handles``, for a flight's own handles."""
    return {
        field.name: getattr(handles, field.name) for field in dataclasses.fields(VehicleHandles)
    }


@dataclasses.dataclass
class FlightRecord:
    """What a flight leaves behind, sampled at the capture rate (rows = time)."""

    t: np.ndarray  # s
    markers: np.ndarray  # (n, 4) captured y_Q, z_Q, y_P, z_P (m), noise included
    state: np.ndarray  # (n, 10) true plant state (see systems/plant.py)
    tension: np.ndarray  # (n,) N
    taut: np.ndarray  # (n,) bool
    reference: np.ndarray  # (n, 4) y_r, ẏ_r, ÿ_r, z_r
    wall_time_s: float = 0.0
    stage: np.ndarray = None  # (n,) the mode switcher's stage, when there is one
    clearance: dict = None  # the clearance monitor's report, when there is one
    online_estimate: np.ndarray = None  # the online identifier's final (K, ω_n, ζ), when flown
    abort_reason: int = 0  # the mode switcher's (systems/mode_switcher.py), when there is one
    slack_window_s: tuple = None  # (s, s): stage III's planned slack cable, when one was planned

    def flight_log(self):
        """The mocap log as an identification :class:`FlightLog` (with the reference y_r)."""
        y_r = None if self.reference is None else self.reference[:, 0]
        return FlightLog.from_arrays(
            t=self.t,
            y_Q=self.markers[:, 0],
            z_Q=self.markers[:, 1],
            y_P=self.markers[:, 2],
            z_P=self.markers[:, 3],
            y_r=y_r,
        )

    def summary(self) -> dict:
        """The flight in numbers (JSON-ready): duration, samples, peak swing, least tension,
        slack samples, wall time and real-time factor."""
        return {
            "duration_s": float(self.t[-1]),
            "samples": int(self.t.size),
            "peak_swing_deg": float(math.degrees(self.peak_swing_rad)),
            "min_tension_n": self.min_tension_n,
            "slack_samples": self.slack_samples,
            "wall_time_s": self.wall_time_s,
            "real_time_factor": float(self.t[-1] / self.wall_time_s),
        }

    @property
    def peak_swing_rad(self) -> float:
        return float(np.max(np.abs(PlantState(self.state.T).theta)))

    @property
    def min_tension_n(self) -> float:
        return float(np.min(self.tension))

    @property
    def slack_samples(self) -> int:
        return int(np.count_nonzero(~self.taut))


def add_log(builder, port, period, name):
    """A logger of ``port`` every ``period`` s, named ``name``."""
    logger = LogVectorOutput(port, builder, period)
    logger.set_name(name)
    return logger


@dataclasses.dataclass(kw_only=True)
class VehicleHalf:
    """The vehicle's half of a flight (all the truth's), each system with its loggers: cameras,
    plant, onboard loop and link. ``frame`` is the port of the captured frames (y_Q, z_Q, y_P,
    z_P) as they reach the desktop, ``command`` the input port the desktop's (F_des, φ_des) go
    to."""

    world: World
    mocap: ZeroOrderHold
    markers_log: VectorLogSink
    mocap_latency: DiscreteTimeDelay | None
    frame: object
    plant: PlanarQuadrotorLoad
    state_log: VectorLogSink
    tension_log: VectorLogSink
    mode_log: VectorLogSink
    attitude_loop: HummingbirdAttitudeLoop
    link_delay: DiscreteTimeDelay | None
    command: object


def add_vehicle_half(builder, world):
    """Add the truth ``world``'s plant, onboard attitude loop, command link and motion capture
    (noise, sampling, latency: ``add_markers``) with their loggers; :class:`VehicleHalf`.
    Nothing that draws from the random generator comes before the markers' noise source."""
    plant = builder.AddNamedSystem("plant", PlanarQuadrotorLoad(world))
    attitude = builder.AddNamedSystem("attitude_loop", HummingbirdAttitudeLoop(world))
    builder.Connect(attitude.get_output_port(), plant.GetInputPort("thrust_torque"))
    builder.Connect(plant.GetOutputPort("attitude"), attitude.GetInputPort("attitude"))
    link = add_delay(builder, world.command_link.delay_s, 2, "command_link")
    command = attitude.GetInputPort("command")
    if link is not None:
        builder.Connect(link.get_output_port(), command)
        command = link.get_input_port()
    _, mocap, latency, frame = add_markers(builder, plant.GetOutputPort("positions"), world)
    period = 1.0 / world.motion_capture.rate_hz
    return VehicleHalf(
        world=world,
        mocap=mocap,
        # The captured frames as held: a log publishes before the same instant's updates, so
        # the entry at t_(k+1) is the frame captured at t_k (simulate() shifts it back).
        markers_log=add_log(builder, mocap.get_output_port(0), period, "markers_log"),
        mocap_latency=latency,
        frame=frame,
        plant=plant,
        state_log=add_log(builder, plant.GetOutputPort("state"), period, "state_log"),
        tension_log=add_log(builder, plant.GetOutputPort("tension"), period, "tension_log"),
        mode_log=add_log(builder, plant.GetOutputPort("cable_mode"), period, "mode_log"),
        attitude_loop=attitude,
        link_delay=link,
        command=command,
    )


def add_outer_loop(builder, lab, frame_port, cable_feedforward=False):
    """Add the desktop's state estimator (after ``frame_port``) and outer PD on the ``lab``'s
    beliefs; ``(estimator, controller)``. The controller's ``reference`` (and optional
    ``feedback``) input is left to the caller, its ``command`` output to the link."""
    estimator = add_estimator(builder, frame_port, lab)
    controller = builder.AddNamedSystem("position_pd", PositionPD(lab, cable_feedforward))
    builder.Connect(estimator.get_output_port(0), controller.GetInputPort("estimate"))
    return estimator, controller


def vehicle_handles(half, lab, estimator, controller):
    """The :class:`VehicleHandles` of a vehicle half and the desktop's estimator and PD."""
    parts = {
        field.name: getattr(half, field.name)
        for field in dataclasses.fields(VehicleHalf)
        if field.name not in ("command", "frame")
    }
    return VehicleHandles(**parts, lab=lab, estimator=estimator, controller=controller)


def add_vehicle(builder, scenario, cable_feedforward=False):
    """Add the vehicle half (``add_vehicle_half``: the truth's plant, attitude loop, link and
    markers) and the desktop's outer loop (``add_outer_loop``: the lab's estimator and
    controller), the controller's command sent over the link. The controller's ``reference``
    (and optional ``feedback``) input is left to the caller.
    """
    scenario = as_scenario(scenario)
    half = add_vehicle_half(builder, scenario.truth)
    estimator, controller = add_outer_loop(builder, scenario.lab, half.frame, cable_feedforward)
    builder.Connect(controller.GetOutputPort("command"), half.command)
    return vehicle_handles(half, scenario.lab, estimator, controller)


def log_port(builder, handles, port, name):
    """Log ``port`` at the capture rate."""
    return add_log(builder, port, 1.0 / handles.world.motion_capture.rate_hz, name)


def connect_reference(builder, handles, y_reference_port, z_r):
    """Feed (y_r, ẏ_r, ÿ_r) from ``y_reference_port`` and a constant z_r to the controller;
    returns the handles with the reference's log."""
    altitude = builder.AddNamedSystem("altitude_reference", ConstantVectorSource([z_r]))
    mux = builder.AddNamedSystem("reference_mux", Multiplexer([3, 1]))
    builder.Connect(y_reference_port, mux.get_input_port(0))
    builder.Connect(altitude.get_output_port(), mux.get_input_port(1))
    builder.Connect(mux.get_output_port(), handles.controller.GetInputPort("reference"))
    return dataclasses.replace(
        handles, reference_log=log_port(builder, handles, mux.get_output_port(), "reference_log")
    )


def start_vehicle(diagram, context, vehicle, x0, command):
    """Seed the noise, put the plant of ``vehicle`` (a :class:`VehicleHalf` or
    :class:`VehicleHandles`) at the hover state ``x0``, start the motion capture as if it had
    watched the markers there and fill the link with ``command`` (each by its own module's
    function); returns the first capture."""
    diagram.SetRandomContext(context, RandomGenerator(vehicle.world.motion_capture.seed))
    vehicle.plant.GetMyMutableContextFromRoot(context).SetContinuousState(np.asarray(x0, float))
    markers = start_markers(context, vehicle.mocap, vehicle.mocap_latency)
    hold_delay(vehicle.link_delay, context, command)
    return markers


def initialize(diagram, context, handles, x0=None):
    """Start the vehicle from hover at ``x0`` (``start_vehicle``, the link filled with the
    controller's hover command) and the estimator at rest at its first capture."""
    world = handles.world
    x0 = hover_state(world, y=handles.lab.hover.y, z=handles.lab.hover.z) if x0 is None else x0
    markers = start_vehicle(diagram, context, handles, x0, handles.controller.command(0.0, 0.0))
    start_estimate(context, handles.estimator, markers)


def start_simulation(diagram, handles, x0=None):
    """A Simulator of the diagram (the world's integrator settings), initialised from hover (or
    ``x0``)."""
    simulator = Simulator(diagram)
    configure(simulator, handles.world)
    initialize(diagram, simulator.get_mutable_context(), handles, x0)
    simulator.Initialize()
    return simulator


def configure(simulator, world):
    """The world's integrator, step and accuracy on ``simulator`` (and its context, whose time
    stays: a config's start time is applied too)."""
    ApplySimulatorConfig(
        SimulatorConfig(
            integration_scheme=world.simulation.integrator,
            max_step_size=world.simulation.max_step,
            accuracy=world.simulation.accuracy,
            use_error_control=True,
            start_time=simulator.get_context().get_time(),
        ),
        simulator,
    )
    simulator.get_mutable_context().SetAccuracy(world.simulation.accuracy)  # witness isolation


def frames_of(world, duration):
    """The capture frames t = 0, h, …, ``duration`` of a flight: their count less one."""
    return int(round(duration / (1.0 / world.motion_capture.rate_hz)))


def end_time(world, duration):
    """Where a flight of ``duration`` s stops: one frame more, so that the last capture is
    logged."""
    return (frames_of(world, duration) + 1) / world.motion_capture.rate_hz


def vehicle_record(vehicle, context, duration):
    """The logged fields of a :class:`FlightRecord` of a flight of ``duration`` s that
    ``vehicle`` (its half or its handles) flew into ``context``: t, markers, state, tension,
    taut."""
    frames = frames_of(vehicle.world, duration)
    captured, data = vehicle.markers_log.FindLog(context), logged(context, frames)
    return {
        "t": captured.sample_times()[: frames + 1].copy(),
        "markers": captured.data().T[1 : frames + 2].copy(),
        "state": data(vehicle.state_log),
        "tension": data(vehicle.tension_log)[:, 0],
        "taut": data(vehicle.mode_log)[:, 0] > 0.5,
    }


def logged(context, frames):
    """A reader of a logger's first ``frames`` + 1 rows (rows = time) in ``context``."""
    return lambda logger: logger.FindLog(context).data().T[: frames + 1]


def record_of(handles, context, duration, wall):
    """The :class:`FlightRecord` of a flight of ``duration`` s flown into ``context`` in
    ``wall`` s."""
    data = logged(context, frames_of(handles.world, duration))
    reference = data(handles.reference_log) if handles.reference_log is not None else None
    return FlightRecord(
        **vehicle_record(handles, context, duration),
        reference=reference,
        wall_time_s=wall,
        **handles.record_parts(context, data),
    )


def simulate(diagram, handles, duration, x0=None):
    """Run the diagram from hover (or ``x0``) for ``duration`` s; return a :class:`FlightRecord`
    sampled at the capture frames t = 0, h, …, duration (one frame more is flown, so that the
    last capture is logged)."""
    simulator = start_simulation(diagram, handles, x0)
    start = time.perf_counter()
    simulator.AdvanceTo(end_time(handles.world, duration))
    return record_of(handles, simulator.get_context(), duration, time.perf_counter() - start)
