"""Identification of the LOES from logged positions (paper §II-C, Eq 8–17), batch and online.

Pipeline: :func:`read_log` (CSV), ``mocap.read_motive`` (a Motive export), ``rosbag.read_bag`` (a
ROS bag) or :meth:`FlightLog.from_samples` (a Drake log), each repaired by one pipeline →
:func:`identify`
→ :class:`LoesEstimate` (``.loes`` is the planning model). The in-flight version is
``quadload_drake.identification.online.OnlineLoesIdentifier``.
"""

from quadload_drake.identification.estimator import DEFAULT_F_MAX, LoesEstimate, identify
from quadload_drake.identification.logs import FlightLog, parse_columns, read_log, write_log

__all__ = [
    "DEFAULT_F_MAX",
    "FlightLog",
    "LoesEstimate",
    "identify",
    "parse_columns",
    "read_log",
    "write_log",
]
