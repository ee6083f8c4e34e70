"""The identification flight (paper §IV-A, Fig 3): hover → the chirp of Eq 23 → hover, with the
online identifier (the recursive DFT of Eq 14) fed by the motion capture."""

from pydrake.systems.framework import DiagramBuilder

from quadload_drake.identification.online import OnlineLoesIdentifier
from quadload_drake.systems.chirp import ChirpSource
from quadload_drake.vehicle import add_vehicle, connect_reference, simulate

__all__ = ["build_identification_flight", "fly_identification", "identification_flight_duration"]


def identification_flight_duration(world):
    c = world.chirp
    return c.start + c.duration + c.settle


def build_identification_flight(scenario):
    """Hover → chirp of Eq 23 → hover (paper §IV-A, Fig 3), with the online identifier
    (recursive DFT, Eq 14) fed by the motion capture. Returns ``(diagram, handles)``.

    The chirp, the hover point and the identifier are the lab's (its flight plan)."""
    builder = DiagramBuilder()
    handles = add_vehicle(builder, scenario)
    lab = handles.lab
    handles.reference = builder.AddNamedSystem("chirp", ChirpSource.from_world(lab))
    connect_reference(builder, handles, handles.reference.get_output_port(), lab.hover.z)
    period = 1.0 / lab.motion_capture.rate_hz
    samples = int(round(identification_flight_duration(lab) / period)) + 1
    handles.online_identifier = builder.AddNamedSystem("online_identifier", OnlineLoesIdentifier(
        lab.motion_capture.rate_hz, samples, f_max=lab.chirp.f_max, offset=period / 2))
    builder.Connect(handles.mocap.get_output_port(0),
                    handles.online_identifier.GetInputPort("positions"))
    diagram = builder.Build()
    diagram.set_name("identification_flight")
    return diagram, handles


def fly_identification(scenario):
    """Build and fly the identification flight; return its :class:`FlightRecord`."""
    diagram, handles = build_identification_flight(scenario)
    return simulate(diagram, handles, identification_flight_duration(handles.lab))

