"""ROS 1 and ROS 2 bags into a Recording, through the rosbags package (``rosbags.highlevel.AnyReader``).

Topic roles and the message types they take:

===============  ==========================  ===============================================================
``scans``        ``sensor_msgs/LaserScan``   stream ``scans``: ``angle_min``, ``angle_increment`` [rad],
                                             ragged ``ranges`` [m] (float32 in the message)
``odometry``     ``nav_msgs/Odometry``       stream ``odometry``: ``x``, ``y``, ``theta`` (yaw) [m, rad] and
                                             the twist's ``v``, ``omega``; stream ``increments`` (``distance``
                                             signed by the forward motion, ``dtheta``) between consecutive
                                             poses; with scans, each scan's ``odometry_increment`` (N, 3), the
                                             pose at scan k relative to that at scan k - 1 (poses linearly
                                             interpolated at the scan times, yaw unwrapped)
``velocity``     ``geometry_msgs/Twist``     stream ``velocity``: ``v`` (linear.x), ``omega`` (angular.z),
                                             stamped with the bag's receive time (Twist has no header)
``imu``          ``sensor_msgs/Imu``         stream ``imu``: ``accel``, ``gyro`` (N, 3)
``gnss``         ``sensor_msgs/NavSatFix``   stream ``gnss``: ``lat``, ``lon`` [rad], ``h`` [m], ``xyz`` ENU
                                             about ``enu_origin`` (metadata; else the first fix),
                                             ``cov`` (N, 3, 3) when the covariance type is known
``groundtruth``  ``geometry_msgs/PoseStamped``  ``groundtruth`` Trajectory
===============  ==========================  ===============================================================

A ``std_msgs/String`` topic ``/locmap/metadata`` (written by ``rosbag_write``) holds the Recording's
metadata as JSON; it is restored (its ``enu_origin`` then places ``xyz``), and the bag's own keys
(``topics``, ``bag``) are added.

Each role's topic is the one named in ``topics`` (``{"scans": "/scan"}``), else the only topic of its type
in the bag; none means the role is absent, several is an error naming them. Times are the headers' stamps [s]
(the receive time for Twist), sorted stably per stream.
"""

from __future__ import annotations

import importlib
import json
from pathlib import Path

import numpy as np

from ...errors import FormatError, SettingsError
from ...geometry import se2, wgs84
from ..recording import Recording, Stream
from ..trajectory import Trajectory

__all__ = ["METADATA_TOPIC", "ROLES", "from_ns", "is_bag", "read_bag", "rosbags", "to_ns"]

ROLES = {
    "scans": "sensor_msgs/msg/LaserScan",
    "odometry": "nav_msgs/msg/Odometry",
    "velocity": "geometry_msgs/msg/Twist",
    "imu": "sensor_msgs/msg/Imu",
    "gnss": "sensor_msgs/msg/NavSatFix",
    "groundtruth": "geometry_msgs/msg/PoseStamped",
}

METADATA_TOPIC = "/locmap/metadata"


def rosbags():
    """The rosbags package, or a SettingsError saying how to install it (the ``bags`` extra)."""
    try:
        return importlib.import_module("rosbags")
    except ModuleNotFoundError:
        raise SettingsError("ROS bags need the rosbags package: pip install 'locmap[bags]'") from None


def to_ns(t) -> np.ndarray:
    """Times [s] (float64) as integer nanoseconds: whole seconds and the rounded fraction apart, so that
    ``from_ns`` gives back the same float64 for times up to ~1e9 s (float64's spacing there is ~1e-7 s)."""
    t = np.asarray(t, dtype=float)
    sec = np.floor(t)
    return sec.astype(np.int64) * 10**9 + np.round((t - sec) * 1e9).astype(np.int64)


def from_ns(ns) -> np.ndarray:
    """Integer nanoseconds as times [s] (float64)."""
    ns = np.asarray(ns, dtype=np.int64)
    return (ns // 10**9).astype(float) + (ns % 10**9).astype(float) * 1e-9


def is_bag(path) -> bool:
    """Whether ``path`` is a ROS 1 bag (``.bag`` file) or a ROS 2 bag folder (``metadata.yaml``)."""
    path = Path(path)
    if path.is_file():
        return path.suffix == ".bag"
    return path.is_dir() and (path / "metadata.yaml").is_file()


def read_bag(path, topics: dict[str, str] | None = None) -> Recording:
    """The bag at ``path`` (ROS 1 file or ROS 2 folder) as a Recording (module docstring for the roles)."""
    rosbags()
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    unknown = sorted(set(topics or {}) - set(ROLES))
    if unknown:
        raise SettingsError(f"unknown topic role(s) {unknown}; roles: {', '.join(ROLES)}")
    try:
        reader = AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        reader.open()
    except AnyReaderError as e:
        raise FormatError(path, None, f"not a readable ROS bag ({e})") from None
    try:
        chosen = _choose(path, {c.topic: c.msgtype for c in reader.connections}, topics or {})
        msgs = {role: [] for role in chosen}
        role_of = {topic: role for role, topic in chosen.items()}
        conns = [c for c in reader.connections if c.topic in role_of or _is_metadata(c)]
        stored = {}
        for conn, stamp, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            if _is_metadata(conn):
                stored = _metadata(path, msg.data)
            else:
                msgs[role_of[conn.topic]].append((stamp, msg))
    finally:
        reader.close()
    return _recording(path, chosen, msgs, stored)


def _is_metadata(conn) -> bool:
    return conn.topic == METADATA_TOPIC and conn.msgtype == "std_msgs/msg/String"


def _metadata(path: Path, text: str) -> dict:
    try:
        out = json.loads(text)
    except json.JSONDecodeError as e:
        raise FormatError(path, None, f"topic {METADATA_TOPIC}: not JSON ({e})") from None
    if not isinstance(out, dict):
        raise FormatError(path, None, f"topic {METADATA_TOPIC}: not a JSON object")
    return out


def _choose(path: Path, available: dict[str, str], topics: dict[str, str]) -> dict[str, str]:
    """Role -> topic: the named ones checked, the rest the only topic of their type."""
    chosen = {}
    for role, msgtype in ROLES.items():
        if role in topics:
            topic = topics[role]
            if topic not in available:
                raise FormatError(path, None, f"no topic {topic!r} ({role}); topics: {sorted(available)}")
            if available[topic] != msgtype:
                raise FormatError(
                    path, None, f"topic {topic!r} is {available[topic]}, but role {role} needs {msgtype}"
                )
            chosen[role] = topic
            continue
        candidates = sorted(t for t, m in available.items() if m == msgtype)
        if len(candidates) > 1:
            raise SettingsError(
                f"{path}: several {msgtype} topics {candidates}; pick one with --topic {role}=NAME"
            )
        if candidates:
            chosen[role] = candidates[0]
    if not chosen:
        raise FormatError(path, None, f"no topic of a type locmap reads ({', '.join(ROLES.values())})")
    return chosen


def _stamps(pairs, header: bool = True) -> tuple[np.ndarray, list]:
    """Times [s] and messages, sorted stably by header stamp (else by receive time)."""
    ns = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec if header else s for s, m in pairs]
    order = np.argsort(np.asarray(ns, dtype=np.int64), kind="stable")
    return from_ns(np.asarray(ns, dtype=np.int64)[order]), [pairs[i][1] for i in order]


def _vec(msgs, attr: str) -> np.ndarray:
    return np.array([[getattr(m, attr).x, getattr(m, attr).y, getattr(m, attr).z] for m in msgs]).reshape(
        -1, 3
    )


def _quat(poses) -> np.ndarray:
    """(N, 4) w x y z of geometry_msgs/Pose messages."""
    return np.array([[p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z] for p in poses])


def _recording(path: Path, chosen: dict[str, str], msgs: dict[str, list], stored: dict) -> Recording:
    metadata = {"name": path.stem, "source": f"ROS bag {path.name}", **stored, "bag": path.name}
    streams, groundtruth, metadata["topics"] = {}, None, dict(chosen)
    if msgs.get("scans"):
        t, m = _stamps(msgs["scans"])
        counts = np.array([len(s.ranges) for s in m], dtype=np.int64)
        fields = {
            "angle_min": np.array([s.angle_min for s in m], dtype=float),
            "angle_increment": np.array([s.angle_increment for s in m], dtype=float),
        }
        ranges = np.concatenate([np.asarray(s.ranges, dtype=float) for s in m])
        streams["scans"] = Stream(t, fields, {"ranges": ranges}, np.concatenate([[0], np.cumsum(counts)]))
    if msgs.get("odometry"):
        t, m = _stamps(msgs["odometry"])
        poses = np.column_stack(
            [_vec([o.pose.pose for o in m], "position")[:, :2], _yaw([o.pose.pose for o in m])]
        )
        twist = [o.twist.twist for o in m]
        v, omega = _vec(twist, "linear")[:, 0], _vec(twist, "angular")[:, 2]
        streams["odometry"] = Stream(
            t, {"x": poses[:, 0], "y": poses[:, 1], "theta": poses[:, 2], "v": v, "omega": omega}
        )
        streams["increments"] = _increments(t, poses)
        if "scans" in streams:
            scans = streams["scans"]
            inc = _increments_at(scans.t, t, poses)
            streams["scans"] = Stream(
                scans.t, {**scans.fields, "odometry_increment": inc}, scans.ragged, scans.offsets
            )
    if msgs.get("velocity"):
        t, m = _stamps(msgs["velocity"], header=False)
        streams["velocity"] = Stream(t, {"v": _vec(m, "linear")[:, 0], "omega": _vec(m, "angular")[:, 2]})
    if msgs.get("imu"):
        t, m = _stamps(msgs["imu"])
        streams["imu"] = Stream(
            t, {"accel": _vec(m, "linear_acceleration"), "gyro": _vec(m, "angular_velocity")}
        )
    if msgs.get("gnss"):
        t, m = _stamps(msgs["gnss"])
        streams["gnss"] = _gnss(t, m, metadata)
    if msgs.get("groundtruth"):
        t, m = _stamps(msgs["groundtruth"])
        poses = [p.pose for p in m]
        groundtruth = Trajectory(t, _vec(poses, "position"), _quat(poses))
    return Recording(str(metadata["name"]), streams, groundtruth=groundtruth, metadata=metadata)


def _yaw(poses) -> np.ndarray:
    """Heading [rad] of geometry_msgs/Pose messages: yaw = atan2(2(wz + xy), 1 - 2(y^2 + z^2))."""
    w, x, y, z = _quat(poses).T
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _increments(t, poses) -> Stream:
    """``distance`` (the travel, signed by the forward motion) and ``dtheta`` between consecutive poses."""
    rel = se2.relative(poses[:-1], poses[1:]) if len(poses) > 1 else np.zeros((0, 3))
    distance = np.copysign(np.hypot(rel[:, 0], rel[:, 1]), rel[:, 0])
    return Stream(t[1:], {"distance": distance, "dtheta": rel[:, 2]})


def _increments_at(ts, t, poses) -> np.ndarray:
    """The odometry motion (N, 3) into each of the times ``ts`` from the one before (row 0 zero)."""
    theta = np.unwrap(poses[:, 2])
    at = np.column_stack(
        [np.interp(ts, t, poses[:, 0]), np.interp(ts, t, poses[:, 1]), np.interp(ts, t, theta)]
    )
    out = np.zeros((len(ts), 3))
    if len(ts) > 1:
        out[1:] = se2.relative(at[:-1], at[1:])
    return out


def _gnss(t, m, metadata) -> Stream:
    lat = np.radians([f.latitude for f in m])
    lon = np.radians([f.longitude for f in m])
    h = np.array([f.altitude for f in m], dtype=float)
    origin = tuple(float(x) for x in metadata.get("enu_origin", (lat[0], lon[0], h[0])))
    metadata["enu_origin"] = origin
    fields = {
        "lat": lat,
        "lon": lon,
        "h": h,
        "xyz": wgs84.ecef_to_enu(wgs84.geodetic_to_ecef(lat, lon, h), *origin),
    }
    known = np.array([f.position_covariance_type for f in m]) > 0
    if np.all(known):
        fields["cov"] = np.array([np.asarray(f.position_covariance, dtype=float).reshape(3, 3) for f in m])
    return Stream(t, fields)
