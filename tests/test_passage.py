"""The pass's rules against the wall's geometry: where stage III ends, the balanced altitude."""

import math

import numpy as np
import pytest

from quadload_drake.geometry.clearance import clearances, wall_faces
from quadload_drake.geometry.passage import balancing_shift, beyond_the_wall, past_the_wall
from quadload_drake.world import World

WORLD = World()
WIN, R, ARM = WORLD.window, WORLD.load.radius, WORLD.quadrotor.arm_length
BOTTOM, TOP = WIN.gap_bottom, WIN.gap_bottom + WIN.gap_height
THROUGH = wall_faces(WIN).far + WORLD.mission.pass_margin_m  # (m) both must be past this


def test_the_pass_ends_once_the_rearmost_near_edge_is_past_the_margin():
    quad_through, load_through = THROUGH + ARM + 0.01, THROUGH + R + 0.01
    assert past_the_wall(WORLD, quad_through, load_through)
    assert not past_the_wall(WORLD, quad_through, THROUGH + R - 0.01)  # the load lags
    assert not past_the_wall(WORLD, THROUGH + ARM - 0.01, load_through)  # the quad lags
    assert beyond_the_wall(WORLD, quad_through, THROUGH + R + 0.003) == pytest.approx(0.003)


def _hanging_load_at(pz, r=0.5):
    """A still system in the gap's plane whose load centre is at height pz."""
    return np.array([WIN.wall_y, pz + r, 0.0, 0.0, r, 0.0, 0.0, 0.0, 0.0, 0.0])


@pytest.mark.parametrize("pz", [BOTTOM + R + 0.03, TOP - R - 0.05])
def test_the_balancing_shift_centres_a_load_between_the_gap_s_edges(pz):
    lower, upper = pz - R - BOTTOM, TOP - pz - R  # the load's clearances to each edge
    assert min(lower, upper) == pytest.approx(clearances(WORLD, _hanging_load_at(pz))[2])
    shifted = clearances(WORLD, _hanging_load_at(pz + balancing_shift(lower, upper, 0.1)))[2]
    assert shifted == pytest.approx(0.5 * WIN.gap_height - R, abs=1e-12)  # the most it can


def test_the_balancing_shift_steps_away_from_the_only_edge_seen():
    assert balancing_shift(0.02, math.inf, 0.1) == 0.1  # only the lower edge near: up
    assert balancing_shift(math.inf, 0.02, 0.1) == -0.1  # only the upper: down
    assert balancing_shift(math.inf, math.inf, 0.1) == 0.0
