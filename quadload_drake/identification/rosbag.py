"""ROS bags: read the quad's and the load's pose topics as a FlightLog, and write one.

Reads a ROS 1 ``.bag`` or a ROS 2 bag folder (sqlite3 ``.db3`` or ``.mcap``) with the pure-Python
``rosbags`` package (the optional ``[ros]`` extra). Each body is one topic of
``geometry_msgs/PoseStamped`` (a VRPN or mocap4ros2 client), ``geometry_msgs/TransformStamped``
or ``nav_msgs/Odometry``; only the position is used. The two streams are aligned on their header
stamps (a quad frame without a load frame within a quarter step is an occlusion, bridged or
refused by the log pipeline); t is the quad's stamp less its first. ROS is z-up and in metres
(REP 103); the swing plane is chosen as in ``mocap.swing_plane``.

See docs/identification.md#inputs.
"""

import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from quadload_drake.common.errors import InputError
from quadload_drake.identification.logs import FlightLog
from quadload_drake.identification.mocap import swing_plane

__all__ = [
    "POSE_TYPES",
    "QUAD_TOPIC",
    "LOAD_TOPIC",
    "STORAGES",
    "is_bag",
    "read_bag",
    "write_bag",
    "require_rosbags",
]

POSE_TYPES = {  # message type -> its position
    "geometry_msgs/msg/PoseStamped": lambda m: m.pose.position,
    "geometry_msgs/msg/TransformStamped": lambda m: m.transform.translation,
    "nav_msgs/msg/Odometry": lambda m: m.pose.pose.position,
}
QUAD_TOPIC, LOAD_TOPIC = "/quad/pose", "/load/pose"  # what write_bag names them
STORAGES = ("sqlite3", "mcap", "ros1")
EPOCH_NS = 1_700_000_000 * 10**9  # the written bag's first stamp


def require_rosbags():
    """The rosbags package, or an InputError naming the [ros] extra that installs it."""
    try:
        import rosbags.highlevel  # noqa: F401
        import rosbags.typesys  # noqa: F401
    except ImportError:
        raise InputError(
            "reading or writing a ROS bag needs the rosbags package: "
            'pip install "quadload-drake[ros]"'
        ) from None
    return rosbags


def is_bag(path) -> bool:
    """A ROS 1 .bag, a ROS 2 bag folder (metadata.yaml), or a .db3/.mcap file inside one."""
    path = Path(path)
    return path.suffix in (".bag", ".db3", ".mcap") or (
        path.is_dir() and (path / "metadata.yaml").is_file()
    )


def _stream(reader, connections, topic, kinds):
    """(stamps ns, (N, 3) positions) of ``topic``, sorted by header stamp."""
    chosen = [c for c in connections if c.topic == topic]
    if not chosen:
        raise InputError(f"no topic {topic!r} in the bag (it has {kinds or 'no topics'})")
    if chosen[0].msgtype not in POSE_TYPES:
        raise InputError(
            f"topic {topic!r} is {chosen[0].msgtype}, not one of {', '.join(POSE_TYPES)}"
        )
    position = POSE_TYPES[chosen[0].msgtype]
    stamps, xyz = [], []
    for connection, _, raw in reader.messages(connections=chosen):
        message = reader.deserialize(raw, connection.msgtype)
        stamps.append(message.header.stamp.sec * 10**9 + message.header.stamp.nanosec)
        p = position(message)
        xyz.append((p.x, p.y, p.z))
    if not stamps:
        raise InputError(f"topic {topic!r} has no messages")
    order = np.argsort(stamps, kind="stable")
    return np.asarray(stamps, dtype=np.int64)[order], np.asarray(xyz, dtype=float)[order]


def read_bag(path, quad_topic, load_topic, axis=None, **options) -> FlightLog:
    """The log of a bag's two pose topics (module doc); ``options`` go to ``from_arrays``."""
    require_rosbags()
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    if path.suffix in (".db3", ".mcap"):
        path = path.parent  # a ROS 2 bag is read as its folder
    try:
        with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
            kinds = ", ".join(f"{c.topic} ({c.msgtype})" for c in reader.connections)
            if not quad_topic or not load_topic:
                raise InputError(
                    f"{path} is a ROS bag: name its pose topics with --quad-topic "
                    f"and --load-topic (it has {kinds or 'no topics'})"
                )
            if quad_topic == load_topic:
                raise InputError(
                    f"--quad-topic and --load-topic are both {quad_topic!r}: give "
                    f"each body its own pose topic (the bag has {kinds})"
                )
            t_Q, quad = _stream(reader, reader.connections, quad_topic, kinds)
            t_P, load_xyz = _stream(reader, reader.connections, load_topic, kinds)
    except (AnyReaderError, FileNotFoundError, OSError) as e:
        raise InputError(
            f"cannot read the bag {path}: {str(e).splitlines()[0] if str(e) else e}"
        ) from None
    tolerance = np.median(np.diff(t_Q)) / 4 if t_Q.size > 1 else 0
    nearest = np.clip(np.searchsorted(t_P, t_Q), 1, max(t_P.size - 1, 1))
    nearest = np.where(
        np.abs(t_P[nearest - 1] - t_Q) <= np.abs(t_P[nearest] - t_Q), nearest - 1, nearest
    )
    matched = np.abs(t_P[nearest] - t_Q) <= tolerance
    load = np.where(matched[:, None], load_xyz[nearest], np.nan)
    y_Q, z_Q, y_P, z_P, plane = swing_plane(quad, load, up=2, axis=axis)
    source = (
        f"ROS bag {path}: {quad_topic} and {load_topic}, {t_Q.size} quad frames aligned on "
        f"header stamps ({np.count_nonzero(matched)} with a load frame), z up; {plane}"
    )
    try:
        return FlightLog.from_arrays(
            (t_Q - t_Q[0]) * 1e-9, y_Q, z_Q, y_P, z_P, source=source, **options
        )
    except InputError as e:
        raise InputError(f"{path}: {e}") from None


def write_bag(path, log: FlightLog, storage="sqlite3") -> Path:
    """Write ``log`` as a bag of two PoseStamped topics (QUAD_TOPIC, LOAD_TOPIC), the swing along
    x, z up, frame ``world``, stamps from EPOCH_NS: a ROS 2 folder (``storage`` sqlite3 or mcap)
    or a ROS 1 file (``ros1``). Made beside ``path`` and moved there whole (onto nothing or an
    empty folder: never overwrites)."""
    require_rosbags()
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Writer2
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    if storage not in STORAGES:
        raise InputError(f"unknown bag storage {storage!r}: use one of {', '.join(STORAGES)}")
    if path.exists() and not (path.is_dir() and not any(path.iterdir())):
        raise InputError(f"{path} exists: a bag is never overwritten")
    ros1 = storage == "ros1"
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    types = store.types
    Pose, Time = types["geometry_msgs/msg/PoseStamped"], types["builtin_interfaces/msg/Time"]
    Header, Point = types["std_msgs/msg/Header"], types["geometry_msgs/msg/Point"]
    pose_type = "geometry_msgs/msg/PoseStamped"
    serialize = store.serialize_ros1 if ros1 else store.serialize_cdr
    path.parent.mkdir(parents=True, exist_ok=True)
    scratch = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}."))
    try:
        draft = scratch / path.name
        writer = (
            Writer1(draft)
            if ros1
            else Writer2(
                draft,
                version=9,
                storage_plugin=(StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3),
            )
        )
        with writer:
            topics = [
                (writer.add_connection(topic, pose_type, typestore=store), y, z)
                for topic, y, z in ((QUAD_TOPIC, log.y_Q, log.z_Q), (LOAD_TOPIC, log.y_P, log.z_P))
            ]
            stamps = EPOCH_NS + np.rint((log.t - log.t[0]) * 1e9).astype(np.int64)
            for i, stamp in enumerate(stamps):
                sec, nanosec = divmod(int(stamp), 10**9)
                header = (
                    Header(seq=i, stamp=Time(sec=sec, nanosec=nanosec), frame_id="world")
                    if ros1
                    else Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id="world")
                )
                for connection, y, z in topics:
                    pose = types["geometry_msgs/msg/Pose"](
                        position=Point(x=float(y[i]), y=0.0, z=float(z[i])),
                        orientation=types["geometry_msgs/msg/Quaternion"](
                            x=0.0, y=0.0, z=0.0, w=1.0
                        ),
                    )
                    writer.write(
                        connection, int(stamp), serialize(Pose(header=header, pose=pose), pose_type)
                    )
        os.replace(draft, path)
    except OSError as e:
        raise InputError(f"cannot write {path}: {e.strerror or e}") from None
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return path
