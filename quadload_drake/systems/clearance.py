"""Clearance of the quad, the cable and the load to the window's wall, and its Drake monitor.

The solid wall (``wall_rectangles``) is two axis-aligned rectangles of the wall's thickness about
``window.wall_y``, below and above the gap. The bodies at a plant state (``systems/plant.py``):
the quad a box at (y_Q, z_Q) rolled by φ (2·arm_length by body_height), the load a circle of
load.radius, the cable the segment from quad to load when taut and, when slack, the ellipse with
foci Q, P and major axis L that holds every cable shape (so its clearance is never above the true
cable's). A clearance is the exact signed distance of a body to the solid wall (m): positive when
free, negative when penetrating (minus the least separating translation); its time rate is n·v of
the body's witness point (Danskin). ``ClearanceMonitor`` finds the minima and contacts by
witness functions; ``flown_clearance`` finds the same after the flight.

Design notes: docs/method.md#clearance.
"""

import dataclasses
import math

import numpy as np
import scipy.optimize
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import (
    EventStatus, LeafSystem, UnrestrictedUpdateEvent, ValueProducer, WitnessFunctionDirection,
)

from quadload_drake.systems.plant import load_position

__all__ = ["BODIES", "EDGES", "wall_faces", "wall_rectangles", "body_geometry", "clearances",
           "clearance_rates", "clearance_table", "balancing_shift", "slack_cable_clearance",
           "beyond_the_wall", "past_the_wall", "ClearanceMonitor", "flown_clearance"]

BODIES = ("quad", "cable", "load")
EDGES = ("lower", "upper")
_BELOW_GROUND = 1.0   # m: the lower rectangle reaches this far below z = 0.
_ABOVE_GAP = 100.0    # m: height of the upper rectangle.
_WATCH = 0.3          # m: the witnesses run only while some body is this close (no body moves
                      # 0.3 m in one step; far from the wall the per-step fold suffices).
ELLIPSE_DIRECTIONS = 72  # directions sampled for a slack cable's clearance (then refined)
_SLACK = 1e-9         # m: a cable shorter than L by more than this is slack (r = L when taut)
_ANGLES = np.linspace(0.0, 2.0 * math.pi, ELLIPSE_DIRECTIONS, endpoint=False)


def wall_faces(window):
    """(near, far) y of the wall's faces (m): the side the flight comes from, the side it leaves by."""
    return window.wall_y - 0.5 * window.thickness, window.wall_y + 0.5 * window.thickness


def wall_rectangles(window):
    """The solid wall as ``{"lower": (y0, y1, z0, z1), "upper": (...)}`` in m."""
    y0, y1 = wall_faces(window)
    top = window.gap_bottom + window.gap_height
    return {"lower": (y0, y1, -_BELOW_GROUND, window.gap_bottom),
            "upper": (y0, y1, top, top + _ABOVE_GAP)}


def _rectangle(y0, y1, z0, z1):
    """(y0, y1, z0, z1, centre y, centre z, half width, half height) for the distance routines."""
    return (y0, y1, z0, z1, 0.5 * (y0 + y1), 0.5 * (z0 + z1), 0.5 * (y1 - y0), 0.5 * (z1 - z0))


def _box_to_rectangle(cy, cz, uy, uz, a, b, rect, bound):
    """Signed distance of a box to an axis-aligned rectangle, or None if provably ≥ ``bound``.

    The box: centre c, unit axis u, half-extents a along u and b across (b = 0: a segment).
    Returns (d, wall point, body point, n): the wall point nearest the body (deepest inside it
    when penetrating), the body's witness point and the unit direction n that increases d.
    """
    y0, y1, z0, z1, my, mz, hy, hz = rect
    vy, vz = -uz, uy
    au, av = abs(uy), abs(uz)
    dy, dz = cy - my, cz - mz
    # Separating-axis overlaps along y, z (the rectangle's axes) and u, v (the box's).
    oy = a * au + b * av + hy - abs(dy)
    oz = a * av + b * au + hz - abs(dz)
    if oy < 0.0 or oz < 0.0:
        gy, gz = min(oy, 0.0), min(oz, 0.0)
        if bound <= 0.0 or gy * gy + gz * gz >= bound * bound:
            return None
    du, dv = dy * uy + dz * uz, dy * vy + dz * vz
    ou = a + hy * au + hz * av - abs(du)
    ov = b + hy * av + hz * au - abs(dv)
    if oy > 0.0 and oz > 0.0 and ou > 0.0 and ov > 0.0:
        ks, kt = math.copysign(1.0, du), math.copysign(1.0, dv)
        depth, of_box, ny, nz = min((oy, False, math.copysign(1.0, dy), 0.0),
                                    (oz, False, 0.0, math.copysign(1.0, dz)),
                                    (ou, True, ks * uy, ks * uz), (ov, True, kt * vy, kt * vz))
        if not of_box:   # a rectangle axis: the box's corner deepest in the wall
            su = -a if ny * uy + nz * uz > 0.0 else a
            sv = -b if ny * vy + nz * vz > 0.0 else b
            py, pz = cy + su * uy + sv * vy, cz + su * uz + sv * vz
        else:                        # a box axis: the wall's corner deepest in the box
            py, pz = (y1 if ny > 0.0 else y0), (z1 if nz > 0.0 else z0)
        return -depth, py, pz, py, pz, ny, nz
    best = math.inf
    ay, az, bvy, bvz = a * uy, a * uz, b * vy, b * vz
    corners = (((cy + ay + bvy, cz + az + bvz), (cy - ay + bvy, cz - az + bvz),
                (cy - ay - bvy, cz - az - bvz), (cy + ay - bvy, cz + az - bvz)) if b > 0.0 else
               ((cy + ay, cz + az), (cy - ay, cz - az)))
    for py, pz in corners:           # box corners to the rectangle
        qy = y0 if py < y0 else (y1 if py > y1 else py)
        qz = z0 if pz < z0 else (z1 if pz > z1 else pz)
        d2 = (py - qy) * (py - qy) + (pz - qz) * (pz - qz)
        if d2 < best:
            best, wy, wz, bpy, bpz = d2, qy, qz, py, pz
    for qy, qz in ((y0, z0), (y0, z1), (y1, z0), (y1, z1)):   # rectangle corners to the box
        ey, ez = qy - cy, qz - cz
        s, t = ey * uy + ez * uz, ey * vy + ez * vz
        sc = -a if s < -a else (a if s > a else s)
        tc = -b if t < -b else (b if t > b else t)
        d2 = (s - sc) * (s - sc) + (t - tc) * (t - tc)
        if d2 < best:
            best, wy, wz = d2, qy, qz
            bpy, bpz = cy + sc * uy + tc * vy, cz + sc * uz + tc * vz
    d = math.sqrt(best)
    if d > 0.0:
        return d, wy, wz, bpy, bpz, (bpy - wy) / d, (bpz - wz) / d
    ny, nz = (math.copysign(1.0, dy), 0.0) if oy < oz else (0.0, math.copysign(1.0, dz))
    return 0.0, wy, wz, bpy, bpz, ny, nz


def _circle_to_rectangle(py, pz, radius, rect, bound):
    """Signed distance of a circle to the rectangle, as :func:`_box_to_rectangle`."""
    y0, y1, z0, z1 = rect[:4]
    qy = y0 if py < y0 else (y1 if py > y1 else py)
    qz = z0 if pz < z0 else (z1 if pz > z1 else pz)
    ey, ez = py - qy, pz - qz
    e = math.sqrt(ey * ey + ez * ez)
    if e > 0.0:
        if e - radius >= bound:
            return None
        ny, nz = ey / e, ez / e
        return e - radius, qy, qz, py - radius * ny, pz - radius * nz, ny, nz
    depth, ny, nz = min((py - y0, -1.0, 0.0), (y1 - py, 1.0, 0.0),
                        (pz - z0, 0.0, -1.0), (z1 - pz, 0.0, 1.0))
    by, bz = py - radius * ny, pz - radius * nz
    return -depth - radius, by, bz, by, bz, ny, nz


def _ellipse_separation(alpha, my, mz, dy, dz, length, rect):
    """Separation (m) of the cable's ellipse (centre m, focal vector D, major axis ``length``)
    from the rectangle along the unit direction(s) at angle(s) ``alpha``: min_E n·x − max_R n·x."""
    ny, nz = np.cos(alpha), np.sin(alpha)
    spread = 0.5 * np.sqrt(np.maximum(length * length - dy * dy - dz * dz + (dy * ny + dz * nz) ** 2,
                                      0.0))
    _, _, _, _, cy, cz, hy, hz = rect
    return (my - cy) * ny + (mz - cz) * nz - spread - hy * np.abs(ny) - hz * np.abs(nz)


def _ellipse_to_rectangle(qy, qz, py, pz, length, rect):
    """Signed distance (m) of the slack cable's ellipse (foci Q, P, major axis ``length``) to the
    rectangle, and the direction (ny, nz) that attains it (module docstring)."""
    my, mz, dy, dz = 0.5 * (qy + py), 0.5 * (qz + pz), py - qy, pz - qz
    separations = _ellipse_separation(_ANGLES, my, mz, dy, dz, length, rect)
    i = int(np.argmax(separations))
    step = 2.0 * math.pi / ELLIPSE_DIRECTIONS
    refined = scipy.optimize.minimize_scalar(
        lambda a: -float(_ellipse_separation(a, my, mz, dy, dz, length, rect)),
        bounds=(_ANGLES[i] - step, _ANGLES[i] + step), method="bounded",
        options={"xatol": 1e-9})
    alpha = refined.x if -refined.fun > separations[i] else _ANGLES[i]
    return max(-refined.fun, float(separations[i])), math.cos(alpha), math.sin(alpha)


def slack_cable_clearance(world, q, p):
    """The clearance (m) of a slack cable from the quad's centre ``q`` to the load's ``p``
    (|p − q| < L) to the wall: the ellipse's (module docstring), never above the true cable's."""
    rects = [_rectangle(*r) for r in wall_rectangles(world.window).values()]
    return min(_ellipse_to_rectangle(*q, *p, world.cable.length, rect)[0] for rect in rects)


def _nearest(rects, zc, distance, *shape):
    """The closer of the two rectangles: (edge index, distance result); the nearer-looking first."""
    first = 0 if zc < 0.5 * (rects[0][3] + rects[1][2]) else 1
    near = distance(*shape, rects[first], math.inf)
    far = distance(*shape, rects[1 - first], near[0])
    if far is not None and far[0] < near[0]:
        return 1 - first, far
    return first, near


def _tied_rate(rect, ny, nz, q, p, centre):
    """The rate of a penetration along the rectangle's axis n by a segment q–p lying across n
    (every point as deep): the slowest along n of its points inside the rectangle's span the
    other way (Danskin: the depth is the least over that tied stretch; the velocity is linear
    along the segment, so the slowest is at an end of the stretch). With the body's ``centre``
    (y, z) on the rectangle's centre line across n, −n is as deep: the faster of the two."""
    y0, y1, z0, z1, my, mz = rect[:6]
    (qa, qb, qva, qvb), (pa, pb, pva, pvb) = q, p
    lo, hi, start, end = (z0, z1, qb, pb) if ny != 0.0 else (y0, y1, qa, pa)
    span = end - start
    ends = ((0.0, 1.0) if span == 0.0 else
            sorted(min(max((v - start) / span, 0.0), 1.0) for v in (lo, hi)))
    rates = [ny * (qva + f * (pva - qva)) + nz * (qvb + f * (pvb - qvb)) for f in ends]
    if (centre[0] == my) if ny != 0.0 else (centre[1] == mz):
        return max(min(rates), -max(rates))
    return min(rates)


class _Scene:
    """The wall and body sizes of a world, ready for :meth:`evaluate`."""

    def __init__(self, world):
        self.rects = tuple(_rectangle(*r) for r in wall_rectangles(world.window).values())
        self.arm = world.quadrotor.arm_length
        self.half_height = 0.5 * world.quadrotor.body_height
        self.radius = world.load.radius
        self.length = world.cable.length

    def evaluate(self, x):
        """Per body (quad, cable, load): (clearance m, its rate m/s, edge index, wall y, z)."""
        y, z, phi, th, r, yd, zd, phid, thd, rd = x.tolist()
        rects = self.rects
        c, s = math.cos(phi), math.sin(phi)
        st, ct = math.sin(th), math.cos(th)
        ly, lz = y + r * st, z - r * ct
        lyd, lzd = yd + rd * st + r * thd * ct, zd - rd * ct + r * thd * st
        out = []
        edge, (d, wy, wz, by, bz, ny, nz) = _nearest(
            rects, z, _box_to_rectangle, y, z, c, s, self.arm, self.half_height)
        rate = ny * (yd - phid * (bz - z)) + nz * (zd + phid * (by - y))
        along, across = ny * c + nz * s, -ny * s + nz * c   # n on the body axes u, v
        if d < 0.0 and (along == 0.0 or across == 0.0):     # a whole side as deep: its slowest
            side = self._deep_side(y, z, c, s, along, across)
            rate = _tied_rate(rects[edge], ny, nz,
                              *[(py, pz, yd - phid * (pz - z), zd + phid * (py - y))
                                for py, pz in side], (y, z))
        out.append((d, rate, edge, wy, wz))
        if r < self.length - _SLACK:
            out.append(self._slack_cable(y, z, ly, lz, yd, zd, lyd, lzd))
        else:
            edge, (d, wy, wz, by, bz, ny, nz) = _nearest(
                rects, 0.5 * (z + lz), _box_to_rectangle, 0.5 * (y + ly), 0.5 * (z + lz), st,
                -ct, 0.5 * r, 0.0)
            f = ((by - y) * st - (bz - z) * ct) / r   # the witness point's place along the cable
            rate = ny * (yd + f * (lyd - yd)) + nz * (zd + f * (lzd - zd))
            if d < 0.0 and ny * st - nz * ct == 0.0:  # n across the cable: all of it is as deep
                rate = _tied_rate(rects[edge], ny, nz, (y, z, yd, zd), (ly, lz, lyd, lzd),
                                  (0.5 * (y + ly), 0.5 * (z + lz)))
            out.append((d, rate, edge, wy, wz))
        edge, (d, wy, wz, by, bz, ny, nz) = _nearest(
            rects, lz, _circle_to_rectangle, ly, lz, self.radius)
        out.append((d, ny * lyd + nz * lzd, edge, wy, wz))
        return out

    def _deep_side(self, y, z, c, s, along, across):
        """The quad box's side lying across the separating axis n (n on its axes: ``along`` u,
        ``across`` v; one of them 0): its two corners, on the side n points away from."""
        a, b = self.arm, self.half_height
        if along == 0.0:
            sv = -b if across > 0.0 else b
            return [(y + su * c - sv * s, z + su * s + sv * c) for su in (a, -a)]
        su = -a if along > 0.0 else a
        return [(y + su * c - sv * s, z + su * s + sv * c) for sv in (b, -b)]

    def _slack_cable(self, y, z, ly, lz, yd, zd, lyd, lzd):
        """The slack cable's (clearance, rate, edge index, wall y, z): the ellipse's distance, its
        rate at the attaining direction n (Danskin) and the wall's corner extreme along n."""
        best = None
        for edge, rect in enumerate(self.rects):
            d, ny, nz = _ellipse_to_rectangle(y, z, ly, lz, self.length, rect)
            if best is None or d < best[0]:
                best = (d, ny, nz, edge, rect)
        d, ny, nz, edge, rect = best
        dy, dz, ddy, ddz = ly - y, lz - z, lyd - yd, lzd - zd
        along = dy * ny + dz * nz
        root = math.sqrt(max(self.length ** 2 - dy * dy - dz * dz + along * along, 1e-18))
        rate = (0.5 * ((yd + lyd) * ny + (zd + lzd) * nz)
                + 0.5 * (dy * ddy + dz * ddz - along * (ddy * ny + ddz * nz)) / root)
        wy = rect[1] if ny > 0.0 else rect[0]
        wz = rect[3] if nz > 0.0 else rect[2]
        return d, rate, edge, wy, wz


def clearances(world, x):
    """Signed distances (quad, cable, load) in m of plant state ``x`` to the wall."""
    return np.array([body[0] for body in _Scene(world).evaluate(np.asarray(x, dtype=float))])


def clearance_rates(world, x):
    """Time rates (quad, cable, load) in m/s of the clearances at plant state ``x``, along its
    velocities (one side's where the clearance has a kink): what the closest-approach witness
    functions of :class:`ClearanceMonitor` read."""
    return np.array([body[1] for body in _Scene(world).evaluate(np.asarray(x, dtype=float))])


def clearance_table(world, states):
    """For plant states (n×10): the clearances (n×3, quad, cable, load; m) and the index into
    EDGES of the edge each is to (n×3)."""
    scene = _Scene(world)
    rows = [scene.evaluate(x) for x in np.asarray(states, dtype=float)]
    return (np.array([[body[0] for body in row] for row in rows]).reshape(-1, len(BODIES)),
            np.array([[body[2] for body in row] for row in rows], dtype=int).reshape(-1, len(BODIES)))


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
    margin = wall_faces(world.window)[1] + world.mission.pass_margin_m
    return min(y_q - world.quadrotor.arm_length, y_p - world.load.radius) - margin


def past_the_wall(world, y_q, y_p):
    """Whether quad and load are both through (``beyond_the_wall`` > 0): the end of stage III,
    the start of the stop."""
    return beyond_the_wall(world, y_q, y_p) > 0.0


def body_geometry(world, x):
    """The bodies' shapes at state ``x`` (m): quad corners (4×2), cable ends (2×2), load circle."""
    y, z, phi = np.asarray(x, dtype=float)[:3]
    u = np.array([math.cos(phi), math.sin(phi)])
    v = np.array([-u[1], u[0]])
    arm, half = world.quadrotor.arm_length, 0.5 * world.quadrotor.body_height
    centre = np.array([y, z])
    load = np.array(load_position(np.asarray(x, dtype=float)))
    corners = np.array([centre + su * arm * u + sv * half * v
                        for su, sv in ((1, 1), (-1, 1), (-1, -1), (1, -1))])
    return {"quad": corners, "cable": np.array([centre, load]),
            "load": {"centre": load, "radius": world.load.radius}}


@dataclasses.dataclass(frozen=True)
class _Record:
    """What the monitor has seen: per body the least clearance (d, t, y, z) and whether it is in
    contact now; per body and edge the least clearance while that edge was the body's nearest;
    the contacts as (t, body index, edge index, y, z)."""
    least: tuple = ((math.inf, math.nan, math.nan, math.nan),) * len(BODIES)
    touching: tuple = (False,) * len(BODIES)
    contacts: tuple = ()
    by_edge: tuple = ((math.inf,) * len(EDGES),) * len(BODIES)

    def __deepcopy__(self, memo):
        return self   # immutable: Drake clones abstract state by deepcopy at every update


class ClearanceMonitor(LeafSystem):
    """Clearance of the quad, cable and load to the wall, checked continuously in time.

    Input ``state`` (the plant's 10-vector); output ``clearance`` (quad, cable, load) in m.
    Per body two witness functions: "contact" (clearance turns non-positive) and "closest
    approach" (its exact time rate turns non-negative, a local minimum), plus a per-step update
    (the ends of monotone stretches and state jumps). Each folds the current clearances into the
    abstract state, so ``report`` gives the exact minima and every contact, also between samples.
    The witnesses are functions of the plant's continuous state, isolated by the integrator: set
    ``context.SetAccuracy(...)`` on the simulator's context. Drake then isolates to 1e-2·accuracy s
    (error control; without an accuracy it raises) or 1e-2·accuracy·max step (fixed step, e.g. the
    world's runge_kutta2; without an accuracy, silently not at all: events at the step's end —
    ``ApplySimulatorConfig`` does not set it). A graze shorter than one integrator step is caught
    at its closest approach and reported with that time.
    """

    def __init__(self, world):
        super().__init__()
        self._scene = _Scene(world)
        self._state = self.DeclareVectorInputPort("state", 10)
        self._evaluation = self.DeclareCacheEntry(
            "clearances and their rates",
            ValueProducer(allocate=lambda: AbstractValue.Make(None), calc=self._calc_evaluation),
            {self._state.ticket()})
        self._record = self.DeclareAbstractState(AbstractValue.Make(_Record()))
        self.DeclareVectorOutputPort("clearance", len(BODIES), self._calc_clearance,
                                     {self._state.ticket()})
        self.DeclarePerStepUnrestrictedUpdateEvent(self._fold)
        fold = UnrestrictedUpdateEvent(lambda context, event, state: self._fold(context, state))
        self._witnesses = []
        for i, body in enumerate(BODIES):
            self._witnesses += [
                self.MakeWitnessFunction(f"{body} contact",
                                         WitnessFunctionDirection.kPositiveThenNonPositive,
                                         lambda context, i=i: self._evaluation.Eval(context)[i][0],
                                         fold),
                self.MakeWitnessFunction(f"{body} closest approach",
                                         WitnessFunctionDirection.kNegativeThenNonNegative,
                                         lambda context, i=i: self._evaluation.Eval(context)[i][1],
                                         fold)]

    def _calc_evaluation(self, context, value):
        value.set_value(self._scene.evaluate(self._state.Eval(context)))

    def _calc_clearance(self, context, output):
        output.SetFromVector([body[0] for body in self._evaluation.Eval(context)])

    def DoGetWitnessFunctions(self, context):
        near = min(body[0] for body in self._evaluation.Eval(context)) < _WATCH
        return self._witnesses if near else []

    def _fold(self, context, state):
        value = state.get_mutable_abstract_state(self._record)
        record = value.get_value()
        new = _folded(record, context.get_time(), self._evaluation.Eval(context))
        if new is record:
            return EventStatus.DidNothing()
        value.set_value(new)
        return EventStatus.Succeeded()

    def report(self, context):
        """The monitor's findings up to the context's time (``context`` is this system's), as
        :func:`_report` gives them."""
        return _report(_folded(context.get_abstract_state(self._record).get_value(),
                               context.get_time(), self._evaluation.Eval(context)))


def _folded(record, t, evaluation):
    """``record`` with the clearances at time t folded in (itself if nothing changed: the
    common case, told before anything is built)."""
    if not any(d < least[0] or d < edges[edge] or (d <= 0.0) != touching
               for (d, _, edge, _, _), least, edges, touching in
               zip(evaluation, record.least, record.by_edge, record.touching)):
        return record
    least, touching, contacts = list(record.least), list(record.touching), record.contacts
    by_edge = [list(edges) for edges in record.by_edge]
    for i, (d, _, edge, y, z) in enumerate(evaluation):
        if d < least[i][0]:
            least[i] = (d, t, y, z)
        if d < by_edge[i][edge]:
            by_edge[i][edge] = d
        if (d <= 0.0) != touching[i]:
            if not touching[i]:
                contacts += ((t, i, edge, y, z),)
            touching[i] = d <= 0.0
    return _Record(tuple(least), tuple(touching), contacts, tuple(map(tuple, by_edge)))


def _report(record):
    """``{"min_clearance_m": {body: m}, "min_clearance_time_s": {body: s},
    "min_clearance_point_m": {body: [y, z]}, "min_clearance_by_edge_m": {edge: m},
    "contacts": [{"t", "body", "edge", "y", "z"}], "collided": bool}``; the point is the
    wall's point nearest the body (deepest in it when penetrating); by edge, the least over
    the bodies while that edge was their nearest (inf: never)."""
    contacts = [{"t": t, "body": BODIES[i], "edge": EDGES[edge], "y": y, "z": z}
                for t, i, edge, y, z in record.contacts]
    return {"min_clearance_m": {b: least[0] for b, least in zip(BODIES, record.least)},
            "min_clearance_time_s": {b: least[1] for b, least in zip(BODIES, record.least)},
            "min_clearance_point_m": {b: [least[2], least[3]]
                                      for b, least in zip(BODIES, record.least)},
            "min_clearance_by_edge_m": {edge: min(body[j] for body in record.by_edge)
                                        for j, edge in enumerate(EDGES)},
            "contacts": contacts, "collided": bool(contacts)}


_TIME_TOLERANCE = 1e-10  # s: the contacts' and closest approaches' times between steps
_STEP_DIP = 0.01         # m: below its least at the steps' ends, a clearance cannot dip between
                         # two (its curvature times a step² is under 1e-4 m here)


def flown_clearance(world, trajectory):
    """The clearance report (``ClearanceMonitor.report``'s fields) of a flown trajectory, judged
    after the flight (``flown.FlownTrajectory``): the clearances at the steps' ends, and between
    two ends each body's contact (its clearance crossing zero, Brent's root) and its closest
    approach (its rate turning non-negative: the clearance minimised over the step), on the
    integrator's own step from the step's start: exact between steps as the monitor's witnesses
    are, without a function in the loop.

    The same report as folding every step's end: the ends folded are those that can change it
    (``_steps_to_fold``: the least per body and per edge, the contacts and the closest approaches
    near a least), told by the clearances of every end at once (``_separated``)."""
    scene, times = _Scene(world), trajectory.times
    fold, search = _steps_to_fold(scene, trajectory.states)
    record, ends = _Record(), {}

    def evaluated(j):
        if j not in ends:
            ends[j] = scene.evaluate(trajectory.states[j])
        return ends[j]

    for j in fold:
        if j in search:
            start = trajectory.start(j)
            begin = scene.evaluate(start) if trajectory.jumped(j - 1) else evaluated(j - 1)
            events = _events(scene, trajectory, j, start, begin, evaluated(j), times[j - 1],
                             times[j]) if times[j] > times[j - 1] else []
            for t in sorted(events):
                record = _folded(record, t, scene.evaluate(trajectory.at(j, t, start)))
        record = _folded(record, times[j], evaluated(j))
    return _report(record)


def _steps_to_fold(scene, states):
    """(the step ends to fold, in order; the steps j to search between ends j−1 and j): the
    first least of each body and of each body and edge, every end where the clearances are not
    told at once (``_separated``: nan) or a body is within _STEP_DIP of the wall, and both
    steps about each end that is a body's local least within _STEP_DIP of its least so far
    (where a closer approach between steps could change the report), with their neighbours."""
    d = _separated(scene, states)                       # (n, bodies, edges), nan: not told
    n = len(states)
    unknown = np.isnan(d).any(axis=(1, 2))
    nearest = np.where(unknown[:, None], np.inf, np.min(d, axis=2))   # (n, bodies)
    edge = np.where(d[:, :, 1] < d[:, :, 0], 1, 0)
    fold = {0, n - 1} | set(np.flatnonzero(unknown).tolist())
    near = np.flatnonzero((nearest <= _STEP_DIP).any(axis=1) | unknown)
    fold |= set(near.tolist())
    search = set(near.tolist()) | set((near + 1).tolist())
    for b in range(d.shape[1]):
        column = nearest[:, b]
        fold.add(int(np.argmin(column)))
        for e in range(d.shape[2]):
            mine = np.where(edge[:, b] == e, column, np.inf)
            if np.isfinite(mine).any():
                fold.add(int(np.argmin(mine)))
        best = np.minimum.accumulate(column)
        dips = np.flatnonzero((column[1:-1] <= column[:-2]) & (column[1:-1] <= column[2:])
                              & (column[1:-1] <= best[:-2] + _STEP_DIP)) + 1
        fold |= set(dips.tolist()) | set((dips - 1).tolist()) | set((dips + 1).tolist())
        search |= set(dips.tolist()) | set((dips + 1).tolist())
    fold = sorted(j for j in fold | {j - 1 for j in search} if 0 <= j < n)
    return fold, {j for j in search if 1 <= j < n}


def _separated(scene, states):
    """Each body's clearance to each rectangle at every state (n × bodies × edges, m), where it
    is the distance between separated convex shapes (the nearest pair has a corner: corners to
    the rectangle, the rectangle's corners to the box or segment; the load's centre to the
    rectangle less its radius); nan where a body may penetrate or the cable is slack (the
    scalar evaluation tells those)."""
    y, z, phi, th, r = (states[:, i] for i in range(5))
    c, s, st, ct = np.cos(phi), np.sin(phi), np.sin(th), np.cos(th)
    ly, lz = y + r * st, z - r * ct
    shapes = ((y, z, c, s, scene.arm, scene.half_height),
              (0.5 * (y + ly), 0.5 * (z + lz), st, -ct, 0.5 * r, 0.0))
    out = np.empty((len(states), len(BODIES), len(scene.rects)))
    for k, rect in enumerate(scene.rects):
        for i, shape in enumerate(shapes):
            out[:, i, k] = _box_gap(*shape, rect)
        y0, y1, z0, z1 = rect[:4]
        e = np.hypot(ly - np.clip(ly, y0, y1), lz - np.clip(lz, z0, z1))
        out[:, 2, k] = np.where(e > 0.0, e - scene.radius, np.nan)
    out[:, 1][r < scene.length - _SLACK] = np.nan
    return out


def _box_gap(cy, cz, uy, uz, a, b, rect):
    """The distance of boxes (arrays: centre c, axis u, half-extents a along and b across) to a
    rectangle where they are separated from it, else nan (``_box_to_rectangle`` for those)."""
    y0, y1, z0, z1, my, mz, hy, hz = rect
    vy, vz = -uz, uy
    au, av = np.abs(uy), np.abs(uz)
    dy, dz = cy - my, cz - mz
    overlap = ((a * au + b * av + hy - np.abs(dy) > 0.0) & (a * av + b * au + hz - np.abs(dz) > 0.0)
               & (a + hy * au + hz * av - np.abs(dy * uy + dz * uz) > 0.0)
               & (b + hy * av + hz * au - np.abs(dy * vy + dz * vz) > 0.0))
    best = np.full(np.shape(cy), np.inf)
    signs = ((1, 1), (-1, 1), (-1, -1), (1, -1)) if b > 0.0 else ((1, 0), (-1, 0))
    for su, sv in signs:
        py, pz = cy + su * a * uy + sv * b * vy, cz + su * a * uz + sv * b * vz
        best = np.minimum(best, (py - np.clip(py, y0, y1)) ** 2 + (pz - np.clip(pz, z0, z1)) ** 2)
    for qy, qz in ((y0, z0), (y0, z1), (y1, z0), (y1, z1)):
        ey, ez = qy - cy, qz - cz
        sa, ta = ey * uy + ez * uz, ey * vy + ez * vz
        best = np.minimum(best, (sa - np.clip(sa, -a, a)) ** 2 + (ta - np.clip(ta, -b, b)) ** 2)
    d = np.sqrt(best)
    return np.where(overlap | (d <= 0.0), np.nan, d)


def _events(scene, trajectory, j, start, begin, end, t0, t1):
    """The times inside step j (t0, t1) where a body touches the wall or comes closest."""
    def clearance(i):
        return lambda t: scene.evaluate(trajectory.at(j, t, start))[i][0]

    times = []
    for i, ((d0, rate0, *_), (d1, rate1, *_)) in enumerate(zip(begin, end)):
        if d0 > 0.0 and d1 <= 0.0:
            times.append(_touch(clearance(i), t0, t1))
        elif rate0 < 0.0 <= rate1:
            closest = scipy.optimize.minimize_scalar(
                clearance(i), bounds=(t0, t1), method="bounded",
                options={"xatol": _TIME_TOLERANCE}).x
            times.append(closest)
            if d0 > 0.0 and clearance(i)(closest) <= 0.0:   # a graze: it touched before
                times.append(_touch(clearance(i), t0, closest))
    return times


def _touch(clearance, t0, t1):
    """The first time in (t0, t1] where ``clearance`` (positive at t0, not at t1) is not
    positive: Brent's root, then the bracket's right side (as a witness's isolation ends)."""
    t = scipy.optimize.brentq(clearance, t0, t1, xtol=_TIME_TOLERANCE)
    step = _TIME_TOLERANCE
    while t < t1 and clearance(t) > 0.0:
        t, step = min(t + step, t1), 2.0 * step
    return t
