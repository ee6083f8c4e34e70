"""The mission's rules of the pass: where it ends, and how the cruise altitude is balanced.

Stage III (paper §IV-C) ends, and the stop begins, once quad and load are both through the wall
(``past_the_wall``), read by the flight's mode switcher and by the planner's prediction alike.
The cruise altitude is balanced between the gap's two edges by ``balancing_shift``, used by the
planner's altitude search and by the rehearsal.
"""

import math

from quadload_drake.geometry.clearance import wall_faces

__all__ = ["balancing_shift", "beyond_the_wall", "past_the_wall"]


def balancing_shift(lower, upper, blind_step):
    """The altitude shift δ (m) that equalises the least clearances to the gap's ``lower`` and
    ``upper`` edges: raising the system by δ widens the one by δ and narrows the other by δ
    (exactly where the nearest wall point is on an edge's face, less at a corner), so
    δ = (upper − lower)/2; when only one edge was ever near (the other inf), ``blind_step``
    away from it; 0 when neither was."""
    if math.isinf(lower) and math.isinf(upper):
        return 0.0
    if math.isinf(lower) or math.isinf(upper):
        return blind_step if math.isinf(upper) else -blind_step
    return 0.5 * (upper - lower)


def beyond_the_wall(world, y_q, y_p):
    """How far (m) the rearmost of quad (centre y_q) and load (centre y_p) is past the wall's far
    face plus ``mission.pass_margin_m``, their near edges: positive once both are through."""
    margin = wall_faces(world.window).far + world.mission.pass_margin_m
    return min(y_q - world.quadrotor.arm_length, y_p - world.load.radius) - margin


def past_the_wall(world, y_q, y_p):
    """Whether quad and load are both through (``beyond_the_wall`` > 0): the end of stage III,
    the start of the stop."""
    return beyond_the_wall(world, y_q, y_p) > 0.0
