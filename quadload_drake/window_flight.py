"""The window flight (paper §IV, stages I–III) at its scripting path; the code is in
:mod:`quadload_drake.flights.window_flight`."""

from quadload_drake.flights.window_flight import (
    PASS_TIME_S,
    build_window_flight,
    fly_window,
    fly_window_dives,
)

__all__ = ["PASS_TIME_S", "build_window_flight", "fly_window", "fly_window_dives"]
