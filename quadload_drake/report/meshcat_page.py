"""The window flight as a Meshcat animation saved as one self-contained HTML page (paper Fig 9).

The motion is planar, in the y–z plane at x = 0 (see ``systems/plant.py``): the quad is a box
(arm span × arm span × body height) rolled by φ about x, the cable a thin cylinder from the quad's
centre to the load's (straight also when slack, as the clearance monitor takes it, and scaled to
the cable's current length r), the load a sphere (drawn at least LOAD_MARKER_RADIUS, so that it
shows at the camera's
distance; its true size is the clearance's), and the wall two boxes with the gap between
them (``geometry.clearance.wall_rectangles``, cut at the ground). The quad's path is drawn blue and
the load's green, as in Fig 9. Every capture sample of the :class:`FlightRecord` (100 Hz) is one
animation frame; the page replays it offline (Drake's ``Meshcat.StaticHtml()``). The camera
frames the flight's extent.
"""

import numpy as np
from pydrake.geometry import Box, Cylinder, Meshcat, MeshcatParams, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix

from quadload_drake.geometry.clearance import wall_rectangles
from quadload_drake.planning.solvers import drake_notes_muted
from quadload_drake.systems.plant import load_position

__all__ = ["ROOT", "replay_html"]

ROOT = "/quadload"  # every object of the replay lives under this Meshcat path
CABLE_RADIUS = 0.004  # m: drawn only
WALL_WIDTH = 2.0  # m: the wall's extent along x (the planar model's wall is infinite)
WALL_ABOVE_GAP = 0.6  # m: how much of the upper wall is drawn
LOAD_MARKER_RADIUS = 0.06  # m: the load is drawn at least this large
CAMERA_DISTANCE = 0.6  # the camera's distance per metre of the flight's extent: Meshcat's 75° view
# then spans ~1.4 times the flight across a 3:2 page
_meshcat = None  # one Meshcat per process, started on first use


def _get_meshcat():
    """The process's Meshcat, served on localhost (started once, reused by every call)."""
    global _meshcat
    if _meshcat is None:
        try:  # (Meshcat announces its URL; the replay is the page, not the URL)
            with drake_notes_muted():
                _meshcat = Meshcat(MeshcatParams(host="localhost"))
        except RuntimeError as e:
            raise RuntimeError(
                f"Meshcat could not start on localhost, so no replay page: {e}"
            ) from e
    return _meshcat


def _pose(y, z, angle=0.0):
    """The pose at (0, y, z) in the y–z plane, rolled by ``angle`` about x."""
    return RigidTransform(RotationMatrix.MakeXRotation(angle), [0.0, y, z])


def _path(points):
    """(n, 2) y–z points as Meshcat's 3×n vertices at x = 0."""
    return np.vstack([np.zeros(len(points)), points[:, 0], points[:, 1]])


def _add_scene(meshcat, world, record, plan):
    q = world.quadrotor
    span = 2.0 * q.arm_length
    meshcat.SetObject(f"{ROOT}/quad", Box(span, span, q.body_height), Rgba(0.15, 0.25, 0.8, 1.0))
    meshcat.SetObject(f"{ROOT}/cable", Cylinder(CABLE_RADIUS, 1.0), Rgba(0.1, 0.1, 0.1, 1.0))
    meshcat.SetObject(
        f"{ROOT}/load",
        Sphere(max(world.load.radius, LOAD_MARKER_RADIUS)),
        Rgba(0.1, 0.75, 0.2, 1.0),
    )
    top = world.window.gap_bottom + world.window.gap_height + WALL_ABOVE_GAP
    for edge, (y0, y1, z0, z1) in wall_rectangles(world.window).items():
        z0, z1 = max(z0, 0.0), min(z1, top)
        meshcat.SetObject(
            f"{ROOT}/wall/{edge}", Box(WALL_WIDTH, y1 - y0, z1 - z0), Rgba(0.7, 0.45, 0.3, 0.6)
        )
        meshcat.SetTransform(f"{ROOT}/wall/{edge}", _pose(0.5 * (y0 + y1), 0.5 * (z0 + z1)))
    x = record.state
    load = np.column_stack(load_position(x))
    meshcat.SetLine(f"{ROOT}/paths/quad", _path(x[:, :2]), 2.0, Rgba(0.15, 0.25, 0.8, 1.0))
    meshcat.SetLine(f"{ROOT}/paths/load", _path(load), 2.0, Rgba(0.1, 0.6, 0.2, 1.0))
    if plan is not None:  # the planned quad path of stage II (τ = t − t_start)
        tau = np.linspace(0.0, plan.tf, 201)
        planned = np.column_stack(
            [
                plan.reference(tau)[0],
                np.interp(tau + world.mission.start, record.t, record.reference[:, 3]),
            ]
        )
        meshcat.SetLine(f"{ROOT}/paths/plan", _path(planned), 1.0, Rgba(0.85, 0.1, 0.1, 1.0))
    points = np.vstack([x[:, :2], load])
    low, high = points.min(axis=0), points.max(axis=0)
    centre = 0.5 * (low + high)
    distance = CAMERA_DISTANCE * max(high - low) + 0.3
    meshcat.SetCameraPose([distance, centre[0], centre[1] + 0.1 * distance], [0.0, *centre])
    return load


def _place(meshcat, x, load, t=None):
    """Pose quad, cable and load at plant state ``x`` (load centre ``load``), recorded at ``t``."""
    y, z, phi, theta, r = x[:5]
    meshcat.SetTransform(f"{ROOT}/quad", _pose(y, z, phi), t)
    # the cylinder's axis (z) rolled by θ points from the load up to the quad
    meshcat.SetTransform(f"{ROOT}/cable", _pose(*(0.5 * (x[:2] + load)), theta), t)
    meshcat.SetProperty(f"{ROOT}/cable", "scale", [1.0, 1.0, float(r)], t)
    meshcat.SetTransform(f"{ROOT}/load", _pose(*load), t)


def replay_html(world, record, plan=None) -> str:
    """The window flight ``record`` as a self-contained HTML page replaying it (paper Fig 9).

    ``plan`` (optional) adds the planned stage-II quad path in red. Raises ``RuntimeError`` when
    Meshcat cannot start.
    """
    meshcat = _get_meshcat()
    meshcat.Delete()
    meshcat.DeleteRecording()
    load = _add_scene(meshcat, world, record, plan)
    _place(meshcat, record.state[0], load[0])  # the still page shows the start
    meshcat.StartRecording(
        frames_per_second=world.motion_capture.rate_hz, set_visualizations_while_recording=False
    )
    for t, x, p in zip(record.t, record.state, load):
        _place(meshcat, x, p, float(t))
    meshcat.StopRecording()
    meshcat.PublishRecording()
    return meshcat.StaticHtml()
