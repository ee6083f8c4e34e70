"""The identification flight (paper §IV-A, Fig 3): hover → the chirp of Eq 23 → hover, with the
online identifier (the recursive DFT of Eq 14) fed by the motion capture.

Design notes: docs/identification.md.
"""

import dataclasses

from pydrake.systems.framework import DiagramBuilder

from quadload_drake.flights.vehicle import (
    VehicleHandles,
    add_vehicle,
    connect_reference,
    simulate,
    vehicle_parts,
)
from quadload_drake.identification.online import OnlineLoesIdentifier
from quadload_drake.systems.chirp import ChirpSource
from quadload_drake.systems.motion_capture import DELAY_TICK

__all__ = [
    "IdentificationFlightHandles",
    "build_identification_flight",
    "fly_identification",
    "identification_flight_duration",
]


@dataclasses.dataclass(kw_only=True)
class IdentificationFlightHandles(VehicleHandles):
    """The vehicle's handles and the identification flight's chirp and online identifier."""

    chirp: ChirpSource
    online_identifier: OnlineLoesIdentifier

    def record_parts(self, context, data):
        identifier = self.online_identifier
        return {
            "online_estimate": identifier.GetOutputPort("estimate")
            .Eval(identifier.GetMyContextFromRoot(context))
            .copy()
        }


def identification_flight_duration(world):
    c = world.chirp
    return c.start + c.duration + c.settle


def build_identification_flight(scenario):
    """Hover → chirp of Eq 23 → hover (paper §IV-A, Fig 3), with the online identifier
    (recursive DFT, Eq 14) fed by the motion capture. Returns ``(diagram, handles)``.

    The chirp, the hover point and the identifier are the lab's (its flight plan)."""
    builder = DiagramBuilder()
    vehicle = add_vehicle(builder, scenario)
    lab = vehicle.lab
    chirp = builder.AddNamedSystem("chirp", ChirpSource.from_world(lab))
    vehicle = connect_reference(builder, vehicle, chirp.get_output_port(), lab.hover.z)
    period = 1.0 / lab.motion_capture.rate_hz
    samples = int(round(identification_flight_duration(lab) / period)) + 1
    identifier = builder.AddNamedSystem(
        "online_identifier",
        OnlineLoesIdentifier(
            lab.motion_capture.rate_hz,
            samples,
            f_max=lab.chirp.f_max,
            offset=period / 2,
            grid=DELAY_TICK,
        ),
    )
    builder.Connect(vehicle.mocap.get_output_port(0), identifier.GetInputPort("positions"))
    diagram = builder.Build()
    diagram.set_name("identification_flight")
    return diagram, IdentificationFlightHandles(
        **vehicle_parts(vehicle), chirp=chirp, online_identifier=identifier
    )


def fly_identification(scenario):
    """Build and fly the identification flight; return its :class:`FlightRecord`."""
    diagram, handles = build_identification_flight(scenario)
    return simulate(diagram, handles, identification_flight_duration(handles.lab))
