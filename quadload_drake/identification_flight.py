"""The identification flight (paper §II-C, Eq 23) at its scripting path; the code is in
:mod:`quadload_drake.flights.identification_flight`."""

from quadload_drake.flights.identification_flight import (
    build_identification_flight,
    fly_identification,
)

__all__ = ["build_identification_flight", "fly_identification"]
