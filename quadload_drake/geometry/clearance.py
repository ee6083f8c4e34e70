"""Clearance of the quad, the cable and the load to the window's wall: plane geometry, no Drake.

The solid wall (``wall_rectangles``) is two axis-aligned rectangles of the wall's thickness centred
on ``window.wall_y``: the ``lower`` one from below the ground (z = −1 m) up to the gap's bottom and
the ``upper`` one from the gap's top up high. The bodies, from a plant state (see
``systems/plant.py``): the quad a box centred at (y_Q, z_Q), rolled by φ, 2·arm_length along its
body y axis (cos φ, sin φ) and body_height across; the cable from the quad's centre to the load's;
the load a circle of load.radius.

The cable: taut (r = L) the straight segment; slack (r < L) the ellipse with foci Q, P and
major axis L, which holds every cable shape (its clearance is never above the true cable's).

A clearance is the exact signed distance of a body to the solid wall in m: positive when free
(the least distance), negative when penetrating (minus the least translation that separates, the
minimum separating-axis overlap, exact for convex polygons). Its time rate is exact too: n·v of
the body's witness point, with n the unit direction that increases the clearance (Danskin).

A ``ClearanceRecord`` folds clearances over time into the least per body and edge and the
contacts; ``flown_clearance`` builds it after a flight from the flown trajectory, and the Drake
monitor (``systems/clearance.py``) during one.

Design notes: docs/method.md#clearance.
"""

import dataclasses
import math
from typing import NamedTuple

import numpy as np
import scipy.optimize

__all__ = [
    "BODIES",
    "EDGES",
    "WallFaces",
    "Rectangle",
    "Distance",
    "EllipseDistance",
    "BodyClearance",
    "ClearanceTable",
    "Circle",
    "BodyGeometry",
    "Least",
    "Contact",
    "wall_faces",
    "wall_rectangles",
    "slack_cable_clearance",
    "ClearanceScene",
    "clearances",
    "clearance_rates",
    "clearance_table",
    "body_geometry",
    "ClearanceRecord",
    "flown_clearance",
]

BODIES = ("quad", "cable", "load")
EDGES = ("lower", "upper")
_BELOW_GROUND = 1.0  # m: the lower rectangle reaches this far below z = 0.
_ABOVE_GAP = 100.0  # m: height of the upper rectangle.
ELLIPSE_DIRECTIONS = 72  # directions sampled for a slack cable's clearance (then refined)
_SLACK = 1e-9  # m: a cable shorter than L by more than this is slack (r = L when taut)
_ANGLES = np.linspace(0.0, 2.0 * math.pi, ELLIPSE_DIRECTIONS, endpoint=False)


class WallFaces(NamedTuple):
    """The y (m) of the wall's faces: the side the flight comes from, the side it leaves by."""

    near: float
    far: float


class Rectangle(NamedTuple):
    """An axis-aligned rectangle (m): y from y0 to y1, z from z0 to z1."""

    y0: float
    y1: float
    z0: float
    z1: float


class _Centred(NamedTuple):
    """A rectangle with its centre (cy, cz) and half sizes (hy, hz), for the distance routines."""

    y0: float
    y1: float
    z0: float
    z1: float
    cy: float
    cz: float
    hy: float
    hz: float


class Distance(NamedTuple):
    """A body's signed distance ``d`` (m) to a rectangle: the wall's point nearest the body
    (deepest inside it when penetrating), the body's witness point and the unit direction n that
    increases d."""

    d: float
    wall_y: float
    wall_z: float
    body_y: float
    body_z: float
    ny: float
    nz: float


class EllipseDistance(NamedTuple):
    """The slack cable's ellipse's signed distance ``d`` (m) to a rectangle and the unit
    direction n that attains it."""

    d: float
    ny: float
    nz: float


class BodyClearance(NamedTuple):
    """A body's clearance (m) to the wall, its time rate (m/s), the index into EDGES of the
    rectangle it is to, and that rectangle's point (m) nearest the body (deepest in it when
    penetrating; a slack cable's: the corner extreme along its direction)."""

    clearance: float
    rate: float
    edge: int
    wall_y: float
    wall_z: float


class ClearanceTable(NamedTuple):
    """Per plant state (rows) and body (columns: BODIES): the clearance (m) and the index into
    EDGES of the edge it is to."""

    clearances: np.ndarray
    edges: np.ndarray


class Circle(NamedTuple):
    """A circle (m): its centre (y, z) and its radius."""

    centre: np.ndarray
    radius: float


class BodyGeometry(NamedTuple):
    """The bodies' shapes (m): the quad's corners (4×2), the cable's ends (2×2: quad, load),
    the load's circle."""

    quad: np.ndarray
    cable: np.ndarray
    load: Circle


class Least(NamedTuple):
    """A body's least clearance (m) so far, its time (s) and the wall's point (m) then."""

    clearance: float
    t: float
    wall_y: float
    wall_z: float


class Contact(NamedTuple):
    """A contact's start: its time (s), the indices into BODIES and EDGES, the wall's point (m)."""

    t: float
    body: int
    edge: int
    y: float
    z: float


def wall_faces(window):
    """The wall's faces (m): the side the flight comes from, the side it leaves by."""
    return WallFaces(window.wall_y - 0.5 * window.thickness, window.wall_y + 0.5 * window.thickness)


def wall_rectangles(window):
    """The solid wall as ``{"lower": Rectangle, "upper": Rectangle}`` in m."""
    y0, y1 = wall_faces(window)
    top = window.gap_bottom + window.gap_height
    return {
        "lower": Rectangle(y0, y1, -_BELOW_GROUND, window.gap_bottom),
        "upper": Rectangle(y0, y1, top, top + _ABOVE_GAP),
    }


def _rectangle(y0, y1, z0, z1):
    """The rectangle with its centre and half sizes, for the distance routines."""
    return _Centred(
        y0, y1, z0, z1, 0.5 * (y0 + y1), 0.5 * (z0 + z1), 0.5 * (y1 - y0), 0.5 * (z1 - z0)
    )


def _box_to_rectangle(cy, cz, uy, uz, a, b, rect, bound):
    """Signed distance of a box to an axis-aligned rectangle, or None if provably ≥ ``bound``.

    The box: centre c, unit axis u, half-extents a along u and b across (b = 0: a segment).
    Returns the ``Distance``.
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
        depth, of_box, ny, nz = min(
            (oy, False, math.copysign(1.0, dy), 0.0),
            (oz, False, 0.0, math.copysign(1.0, dz)),
            (ou, True, ks * uy, ks * uz),
            (ov, True, kt * vy, kt * vz),
        )
        if not of_box:  # a rectangle axis: the box's corner deepest in the wall
            su = -a if ny * uy + nz * uz > 0.0 else a
            sv = -b if ny * vy + nz * vz > 0.0 else b
            py, pz = cy + su * uy + sv * vy, cz + su * uz + sv * vz
        else:  # a box axis: the wall's corner deepest in the box
            py, pz = (y1 if ny > 0.0 else y0), (z1 if nz > 0.0 else z0)
        return Distance(-depth, py, pz, py, pz, ny, nz)
    best = math.inf
    ay, az, bvy, bvz = a * uy, a * uz, b * vy, b * vz
    corners = (
        (
            (cy + ay + bvy, cz + az + bvz),
            (cy - ay + bvy, cz - az + bvz),
            (cy - ay - bvy, cz - az - bvz),
            (cy + ay - bvy, cz + az - bvz),
        )
        if b > 0.0
        else ((cy + ay, cz + az), (cy - ay, cz - az))
    )
    for py, pz in corners:  # box corners to the rectangle
        qy = y0 if py < y0 else (y1 if py > y1 else py)
        qz = z0 if pz < z0 else (z1 if pz > z1 else pz)
        d2 = (py - qy) * (py - qy) + (pz - qz) * (pz - qz)
        if d2 < best:
            best, wy, wz, bpy, bpz = d2, qy, qz, py, pz
    for qy, qz in ((y0, z0), (y0, z1), (y1, z0), (y1, z1)):  # rectangle corners to the box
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
        return Distance(d, wy, wz, bpy, bpz, (bpy - wy) / d, (bpz - wz) / d)
    ny, nz = (math.copysign(1.0, dy), 0.0) if oy < oz else (0.0, math.copysign(1.0, dz))
    return Distance(0.0, wy, wz, bpy, bpz, ny, nz)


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
        return Distance(e - radius, qy, qz, py - radius * ny, pz - radius * nz, ny, nz)
    depth, ny, nz = min(
        (py - y0, -1.0, 0.0), (y1 - py, 1.0, 0.0), (pz - z0, 0.0, -1.0), (z1 - pz, 0.0, 1.0)
    )
    by, bz = py - radius * ny, pz - radius * nz
    return Distance(-depth - radius, by, bz, by, bz, ny, nz)


def _ellipse_separation(alpha, my, mz, dy, dz, length, rect):
    """Separation (m) of the cable's ellipse (centre m, focal vector D, major axis ``length``)
    from the rectangle along the unit direction(s) at angle(s) ``alpha``: min_E n·x − max_R n·x."""
    ny, nz = np.cos(alpha), np.sin(alpha)
    spread = 0.5 * np.sqrt(
        np.maximum(length * length - dy * dy - dz * dz + (dy * ny + dz * nz) ** 2, 0.0)
    )
    _, _, _, _, cy, cz, hy, hz = rect
    return (my - cy) * ny + (mz - cz) * nz - spread - hy * np.abs(ny) - hz * np.abs(nz)


def _ellipse_to_rectangle(qy, qz, py, pz, length, rect):
    """The ``EllipseDistance`` of the slack cable's ellipse (foci Q, P, major axis ``length``) to
    the rectangle (module docstring)."""
    my, mz, dy, dz = 0.5 * (qy + py), 0.5 * (qz + pz), py - qy, pz - qz
    separations = _ellipse_separation(_ANGLES, my, mz, dy, dz, length, rect)
    i = int(np.argmax(separations))
    step = 2.0 * math.pi / ELLIPSE_DIRECTIONS
    refined = scipy.optimize.minimize_scalar(
        lambda a: -float(_ellipse_separation(a, my, mz, dy, dz, length, rect)),
        bounds=(_ANGLES[i] - step, _ANGLES[i] + step),
        method="bounded",
        options={"xatol": 1e-9},
    )
    alpha = refined.x if -refined.fun > separations[i] else _ANGLES[i]
    return EllipseDistance(
        max(-refined.fun, float(separations[i])), math.cos(alpha), math.sin(alpha)
    )


def slack_cable_clearance(world, q, p):
    """The clearance (m) of a slack cable from the quad's centre ``q`` to the load's ``p``
    (|p − q| < L) to the wall: the ellipse's (module docstring), never above the true cable's."""
    rects = [_rectangle(*r) for r in wall_rectangles(world.window).values()]
    return min(_ellipse_to_rectangle(*q, *p, world.cable.length, rect)[0] for rect in rects)


def _nearest(rects, zc, distance, *shape):
    """The closer of the two rectangles: (edge index, its ``Distance``), the nearer-looking
    first."""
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
    ends = (
        (0.0, 1.0)
        if span == 0.0
        else sorted(min(max((v - start) / span, 0.0), 1.0) for v in (lo, hi))
    )
    rates = [ny * (qva + f * (pva - qva)) + nz * (qvb + f * (pvb - qvb)) for f in ends]
    if (centre[0] == my) if ny != 0.0 else (centre[1] == mz):
        return max(min(rates), -max(rates))
    return min(rates)


class ClearanceScene:
    """The wall and body sizes of a world, ready for :meth:`evaluate`."""

    def __init__(self, world):
        self.rects = tuple(_rectangle(*r) for r in wall_rectangles(world.window).values())
        self.arm = world.quadrotor.arm_length
        self.half_height = 0.5 * world.quadrotor.body_height
        self.radius = world.load.radius
        self.length = world.cable.length

    def evaluate(self, x):
        """Per body (BODIES) its ``BodyClearance`` at plant state ``x``."""
        y, z, phi, th, r, yd, zd, phid, thd, rd = x.tolist()
        rects = self.rects
        c, s = math.cos(phi), math.sin(phi)
        st, ct = math.sin(th), math.cos(th)
        ly, lz = y + r * st, z - r * ct
        lyd, lzd = yd + rd * st + r * thd * ct, zd - rd * ct + r * thd * st
        out = []
        edge, (d, wy, wz, by, bz, ny, nz) = _nearest(
            rects, z, _box_to_rectangle, y, z, c, s, self.arm, self.half_height
        )
        rate = ny * (yd - phid * (bz - z)) + nz * (zd + phid * (by - y))
        along, across = ny * c + nz * s, -ny * s + nz * c  # n on the body axes u, v
        if d < 0.0 and (along == 0.0 or across == 0.0):  # a whole side as deep: its slowest
            side = self._deep_side(y, z, c, s, along, across)
            rate = _tied_rate(
                rects[edge],
                ny,
                nz,
                *[(py, pz, yd - phid * (pz - z), zd + phid * (py - y)) for py, pz in side],
                (y, z),
            )
        out.append(BodyClearance(d, rate, edge, wy, wz))
        if r < self.length - _SLACK:
            out.append(self._slack_cable(y, z, ly, lz, yd, zd, lyd, lzd))
        else:
            edge, (d, wy, wz, by, bz, ny, nz) = _nearest(
                rects,
                0.5 * (z + lz),
                _box_to_rectangle,
                0.5 * (y + ly),
                0.5 * (z + lz),
                st,
                -ct,
                0.5 * r,
                0.0,
            )
            f = ((by - y) * st - (bz - z) * ct) / r  # the witness point's place along the cable
            rate = ny * (yd + f * (lyd - yd)) + nz * (zd + f * (lzd - zd))
            if d < 0.0 and ny * st - nz * ct == 0.0:  # n across the cable: all of it is as deep
                rate = _tied_rate(
                    rects[edge],
                    ny,
                    nz,
                    (y, z, yd, zd),
                    (ly, lz, lyd, lzd),
                    (0.5 * (y + ly), 0.5 * (z + lz)),
                )
            out.append(BodyClearance(d, rate, edge, wy, wz))
        edge, (d, wy, wz, by, bz, ny, nz) = _nearest(
            rects, lz, _circle_to_rectangle, ly, lz, self.radius
        )
        out.append(BodyClearance(d, ny * lyd + nz * lzd, edge, wy, wz))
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
        """The slack cable's ``BodyClearance``: the ellipse's distance, its rate at the attaining
        direction n (Danskin) and the wall's corner extreme along n."""
        best = None
        for edge, rect in enumerate(self.rects):
            d, ny, nz = _ellipse_to_rectangle(y, z, ly, lz, self.length, rect)
            if best is None or d < best[0]:
                best = (d, ny, nz, edge, rect)
        d, ny, nz, edge, rect = best
        dy, dz, ddy, ddz = ly - y, lz - z, lyd - yd, lzd - zd
        along = dy * ny + dz * nz
        root = math.sqrt(max(self.length**2 - dy * dy - dz * dz + along * along, 1e-18))
        rate = (
            0.5 * ((yd + lyd) * ny + (zd + lzd) * nz)
            + 0.5 * (dy * ddy + dz * ddz - along * (ddy * ny + ddz * nz)) / root
        )
        wy = rect[1] if ny > 0.0 else rect[0]
        wz = rect[3] if nz > 0.0 else rect[2]
        return BodyClearance(d, rate, edge, wy, wz)


def clearances(world, x):
    """Signed distances (quad, cable, load) in m of plant state ``x`` to the wall."""
    evaluation = ClearanceScene(world).evaluate(np.asarray(x, dtype=float))
    return np.array([body.clearance for body in evaluation])


def clearance_rates(world, x):
    """Time rates (quad, cable, load) in m/s of the clearances at plant state ``x``, along its
    velocities (one side's where the clearance has a kink): what the closest-approach witness
    functions of the monitor (``systems/clearance.py``) read."""
    evaluation = ClearanceScene(world).evaluate(np.asarray(x, dtype=float))
    return np.array([body.rate for body in evaluation])


def clearance_table(world, states):
    """The ``ClearanceTable`` of plant states (n×10): n×3 clearances (m) and edge indices."""
    scene = ClearanceScene(world)
    rows = [scene.evaluate(x) for x in np.asarray(states, dtype=float)]
    return ClearanceTable(
        np.array([[body.clearance for body in row] for row in rows]).reshape(-1, len(BODIES)),
        np.array([[body.edge for body in row] for row in rows], dtype=int).reshape(-1, len(BODIES)),
    )


def body_geometry(world, x):
    """The bodies' shapes (``BodyGeometry``, m) at plant state ``x``; the load at
    (y_Q + r sin θ, z_Q − r cos θ) (``systems/plant.py``)."""
    y, z, phi, theta, r = np.asarray(x, dtype=float)[:5]
    u = np.array([math.cos(phi), math.sin(phi)])
    v = np.array([-u[1], u[0]])
    arm, half = world.quadrotor.arm_length, 0.5 * world.quadrotor.body_height
    centre = np.array([y, z])
    load = np.array([y + r * np.sin(theta), z - r * np.cos(theta)])
    corners = np.array(
        [centre + su * arm * u + sv * half * v for su, sv in ((1, 1), (-1, 1), (-1, -1), (1, -1))]
    )
    return BodyGeometry(corners, np.array([centre, load]), Circle(load, world.load.radius))


@dataclasses.dataclass(frozen=True)
class ClearanceRecord:
    """The clearances seen so far: per body its ``Least`` and whether it is in contact now; per
    body and edge the least clearance while that edge was the body's nearest; the ``Contact``s."""

    least: tuple = (Least(math.inf, math.nan, math.nan, math.nan),) * len(BODIES)
    touching: tuple = (False,) * len(BODIES)
    contacts: tuple = ()
    by_edge: tuple = ((math.inf,) * len(EDGES),) * len(BODIES)

    def __deepcopy__(self, memo):
        return self  # immutable: Drake clones abstract state by deepcopy at every update

    def folded(self, t, evaluation):
        """This record with the clearances at time t (``ClearanceScene.evaluate``) folded in
        (itself if nothing changed: the common case, told before anything is built)."""
        if not any(
            d < least.clearance or d < edges[edge] or (d <= 0.0) != touching
            for (d, _, edge, _, _), least, edges, touching in zip(
                evaluation, self.least, self.by_edge, self.touching
            )
        ):
            return self
        least, touching, contacts = list(self.least), list(self.touching), self.contacts
        by_edge = [list(edges) for edges in self.by_edge]
        for i, (d, _, edge, y, z) in enumerate(evaluation):
            if d < least[i].clearance:
                least[i] = Least(d, t, y, z)
            if d < by_edge[i][edge]:
                by_edge[i][edge] = d
            if (d <= 0.0) != touching[i]:
                if not touching[i]:
                    contacts += (Contact(t, i, edge, y, z),)
                touching[i] = d <= 0.0
        return ClearanceRecord(tuple(least), tuple(touching), contacts, tuple(map(tuple, by_edge)))

    def report(self):
        """``{"min_clearance_m": {body: m}, "min_clearance_time_s": {body: s},
        "min_clearance_point_m": {body: [y, z]}, "min_clearance_by_edge_m": {edge: m},
        "contacts": [{"t", "body", "edge", "y", "z"}], "collided": bool}``; the point is the
        wall's point nearest the body (deepest in it when penetrating); by edge, the least over
        the bodies while that edge was their nearest (inf: never)."""
        contacts = [
            {"t": t, "body": BODIES[i], "edge": EDGES[edge], "y": y, "z": z}
            for t, i, edge, y, z in self.contacts
        ]
        return {
            "min_clearance_m": {b: least.clearance for b, least in zip(BODIES, self.least)},
            "min_clearance_time_s": {b: least.t for b, least in zip(BODIES, self.least)},
            "min_clearance_point_m": {
                b: [least.wall_y, least.wall_z] for b, least in zip(BODIES, self.least)
            },
            "min_clearance_by_edge_m": {
                edge: min(body[j] for body in self.by_edge) for j, edge in enumerate(EDGES)
            },
            "contacts": contacts,
            "collided": bool(contacts),
        }


_TIME_TOLERANCE = 1e-10  # s: the contacts' and closest approaches' times between steps
_STEP_DIP = 0.01  # m: below its least at the steps' ends, a clearance cannot dip between
# two (its curvature times a step² is under 1e-4 m here)


def flown_clearance(world, trajectory):
    """The clearance report (``ClearanceRecord.report``) of a flown trajectory, judged after
    the flight (``flown.FlownTrajectory``): the clearances at the steps' ends, and between
    two ends each body's contact (its clearance crossing zero, Brent's root) and its closest
    approach (its rate turning non-negative: the clearance minimised over the step), on the
    integrator's own step from the step's start: exact between steps as the monitor's witnesses
    are, without a function in the loop.

    The same report as folding every step's end: the ends folded are those that can change it
    (``_steps_to_fold``: the least per body and per edge, the contacts and the closest approaches
    near a least), told by the clearances of every end at once (``_separated``)."""
    scene, times = ClearanceScene(world), trajectory.times
    fold, search = _steps_to_fold(scene, trajectory.states)
    record, ends = ClearanceRecord(), {}

    def evaluated(j):
        if j not in ends:
            ends[j] = scene.evaluate(trajectory.states[j])
        return ends[j]

    for j in fold:
        if j in search:
            start = trajectory.start(j)
            begin = scene.evaluate(start) if trajectory.jumped(j - 1) else evaluated(j - 1)
            events = (
                _events(scene, trajectory, j, start, begin, evaluated(j), times[j - 1], times[j])
                if times[j] > times[j - 1]
                else []
            )
            for t in sorted(events):
                record = record.folded(t, scene.evaluate(trajectory.at(j, t, start)))
        record = record.folded(times[j], evaluated(j))
    return record.report()


def _steps_to_fold(scene, states):
    """(the step ends to fold, in order; the steps j to search between ends j−1 and j): the
    first least of each body and of each body and edge, every end where the clearances are not
    told at once (``_separated``: nan) or a body is within _STEP_DIP of the wall, and both
    steps about each end that is a body's local least within _STEP_DIP of its least so far
    (where a closer approach between steps could change the report), with their neighbours."""
    d = _separated(scene, states)  # (n, bodies, edges), nan: not told
    n = len(states)
    unknown = np.isnan(d).any(axis=(1, 2))
    nearest = np.where(unknown[:, None], np.inf, np.min(d, axis=2))  # (n, bodies)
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
        dips = (
            np.flatnonzero(
                (column[1:-1] <= column[:-2])
                & (column[1:-1] <= column[2:])
                & (column[1:-1] <= best[:-2] + _STEP_DIP)
            )
            + 1
        )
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
    shapes = (
        (y, z, c, s, scene.arm, scene.half_height),
        (0.5 * (y + ly), 0.5 * (z + lz), st, -ct, 0.5 * r, 0.0),
    )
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
    overlap = (
        (a * au + b * av + hy - np.abs(dy) > 0.0)
        & (a * av + b * au + hz - np.abs(dz) > 0.0)
        & (a + hy * au + hz * av - np.abs(dy * uy + dz * uz) > 0.0)
        & (b + hy * av + hz * au - np.abs(dy * vy + dz * vz) > 0.0)
    )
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
        return lambda t: scene.evaluate(trajectory.at(j, t, start))[i].clearance

    times = []
    for i, ((d0, rate0, *_), (d1, rate1, *_)) in enumerate(zip(begin, end)):
        if d0 > 0.0 and d1 <= 0.0:
            times.append(_touch(clearance(i), t0, t1))
        elif rate0 < 0.0 <= rate1:
            closest = scipy.optimize.minimize_scalar(
                clearance(i), bounds=(t0, t1), method="bounded", options={"xatol": _TIME_TOLERANCE}
            ).x
            times.append(closest)
            if d0 > 0.0 and clearance(i)(closest) <= 0.0:  # a graze: it touched before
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
