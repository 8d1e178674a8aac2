"""A Recording, or a run's estimate, written as a ROS 1 bag (a ``.bag`` file) or a ROS 2 bag (a folder), with
rosbags' writers and typestores (ROS 1 Noetic, ROS 2 Humble message definitions).

What is written (the topics ``locmap.data.formats.rosbag`` reads back):

- ``scans`` -> ``/scan`` ``sensor_msgs/LaserScan`` (angles and ranges as float32: the message's types);
- the scans' ``odometry_increment`` -> ``/odom`` ``nav_msgs/Odometry`` at the scan times, the increments
  composed from the origin, X_k = X_{k-1} (+) u_k; without them, an ``odometry`` stream's ``x``, ``y``,
  ``theta`` (and ``v``, ``omega``);
- ``velocity`` -> ``/cmd_vel`` ``geometry_msgs/Twist`` (linear.x = v, angular.z = omega);
- ``imu`` -> ``/imu`` ``sensor_msgs/Imu`` (no orientation: orientation_covariance[0] = -1);
- ``gnss`` with ``lat``/``lon``/``h`` -> ``/fix`` ``sensor_msgs/NavSatFix`` (degrees; ``cov`` as the position
  covariance, type KNOWN, else UNKNOWN);
- ``groundtruth`` -> ``/groundtruth`` ``geometry_msgs/PoseStamped`` in frame ``map``;
- the metadata -> ``/locmap/metadata`` ``std_msgs/String``, JSON, once at the first event.

Other streams have no message here and are listed in the returned ``skipped``. An estimate (a run folder's
estimate.tum, with estimate.npz's covariance over x, y, z, roll, pitch, yaw / theta where present) goes as
``/estimate/path`` ``nav_msgs/Path`` (one message, the whole path) and ``/estimate/odom``
``nav_msgs/Odometry`` with the pose covariance, for RViz.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ...errors import SettingsError
from ...geometry import se2
from ..disk import jsonable
from ..recording import Recording
from ..trajectory import Trajectory
from .rosbag import METADATA_TOPIC, ROLES, rosbags, to_ns
from .tum import read_tum

__all__ = ["TOPICS", "write_bag", "write_estimate_bag"]

TOPICS = {
    "scans": "/scan",
    "odometry": "/odom",
    "velocity": "/cmd_vel",
    "imu": "/imu",
    "gnss": "/fix",
    "groundtruth": "/groundtruth",
}
COV_AXES = {"x": 0, "y": 1, "z": 2, "roll": 3, "pitch": 4, "yaw": 5, "theta": 5}


class _Bag:
    """One open bag writer: ``ros2`` picks the format; ``put`` serializes and writes a message."""

    def __init__(self, path: Path, ros2: bool):
        rosbags()
        from rosbags.typesys import Stores, get_typestore

        if path.exists():
            raise SettingsError(f"{path} exists; remove it first (bags are never overwritten)")
        self.ros2 = ros2
        self.store = get_typestore(Stores.ROS2_HUMBLE if ros2 else Stores.ROS1_NOETIC)
        self.T = self.store.types
        if ros2:
            from rosbags.rosbag2 import Writer

            self.writer = Writer(path, version=9)
        else:
            from rosbags.rosbag1 import Writer

            self.writer = Writer(path)
        self.conns = {}

    def __enter__(self):
        self.writer.open()
        return self

    def __exit__(self, *exc):
        self.writer.close()

    def put(self, topic: str, msgtype: str, ns: int, msg) -> None:
        if topic not in self.conns:
            self.conns[topic] = self.writer.add_connection(topic, msgtype, typestore=self.store)
        data = (
            self.store.serialize_cdr(msg, msgtype) if self.ros2 else self.store.serialize_ros1(msg, msgtype)
        )
        self.writer.write(self.conns[topic], int(ns), data)

    def header(self, ns: int, frame: str):
        stamp = self.T["builtin_interfaces/msg/Time"](sec=int(ns // 10**9), nanosec=int(ns % 10**9))
        if self.ros2:
            return self.T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)
        return self.T["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=frame)

    def vec(self, v):
        return self.T["geometry_msgs/msg/Vector3"](x=float(v[0]), y=float(v[1]), z=float(v[2]))

    def pose(self, xyz, quat):
        """geometry_msgs/Pose from a position and a w x y z quaternion."""
        T = self.T
        w, x, y, z = (float(q) for q in quat)
        return T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2])),
            orientation=T["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w),
        )

    def odometry(self, ns, xyz, quat, cov, v=0.0, omega=0.0):
        T = self.T
        twist = T["geometry_msgs/msg/Twist"](linear=self.vec([v, 0, 0]), angular=self.vec([0, 0, omega]))
        return T["nav_msgs/msg/Odometry"](
            header=self.header(ns, "odom"),
            child_frame_id="base_link",
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=self.pose(xyz, quat), covariance=cov.ravel()),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)),
        )


def write_bag(rec: Recording, path, ros2: bool = False) -> list[str]:
    """Write ``rec`` as a bag at ``path`` (module docstring); returns the streams it could not write."""
    path = Path(path)
    written = {"scans", "velocity", "imu", "gnss"} | ({"odometry"} if "odometry" in rec else set())
    with _Bag(path, ros2) as bag:
        if "scans" in rec:
            _scans(bag, rec["scans"])
        _odometry(bag, rec)
        if "velocity" in rec:
            s = rec["velocity"]
            for t, v, w in zip(to_ns(s.t), s["v"], s["omega"], strict=True):
                msg = bag.T[ROLES["velocity"]](linear=bag.vec([v, 0, 0]), angular=bag.vec([0, 0, w]))
                bag.put(TOPICS["velocity"], ROLES["velocity"], t, msg)
        if "imu" in rec:
            _imu(bag, rec["imu"])
        if "gnss" in rec:
            _gnss(bag, rec["gnss"])
        if rec.groundtruth is not None:
            _poses(bag, rec.groundtruth)
        text = json.dumps(jsonable(dict(rec.metadata)))
        bag.put(
            METADATA_TOPIC, "std_msgs/msg/String", to_ns(rec.span[0]), bag.T["std_msgs/msg/String"](data=text)
        )
    return sorted(set(rec.streams) - written)


def _scans(bag: _Bag, s) -> None:
    n = np.diff(s.offsets)
    amin, inc = s["angle_min"], s["angle_increment"]
    ranges = s["ranges"]
    for k, t in enumerate(to_ns(s.t)):
        r = np.asarray(ranges[s.offsets[k] : s.offsets[k + 1]], dtype=np.float32)
        msg = bag.T[ROLES["scans"]](
            header=bag.header(t, "laser"),
            angle_min=float(amin[k]),
            angle_max=float(amin[k] + inc[k] * max(n[k] - 1, 0)),
            angle_increment=float(inc[k]),
            time_increment=0.0,
            scan_time=0.0,
            range_min=0.0,
            range_max=float(r.max()) if len(r) else 0.0,
            ranges=r,
            intensities=np.zeros(0, dtype=np.float32),
        )
        bag.put(TOPICS["scans"], ROLES["scans"], t, msg)


def _odometry(bag: _Bag, rec: Recording) -> None:
    """Odometry from the scans' raw increments composed from the origin, else from an ``odometry`` stream."""
    if "scans" in rec and "odometry_increment" in rec["scans"].fields:
        t, inc = rec["scans"].t, np.asarray(rec["scans"]["odometry_increment"], dtype=float)
        poses = np.zeros((len(t), 3))
        for k in range(1, len(t)):
            poses[k] = se2.compose(poses[k - 1], inc[k])
        v = omega = np.zeros(len(t))
    elif "odometry" in rec:
        s = rec["odometry"]
        t, poses = s.t, np.column_stack([s["x"], s["y"], s["theta"]])
        v, omega = s.fields.get("v", np.zeros(len(t))), s.fields.get("omega", np.zeros(len(t)))
    else:
        return
    traj = Trajectory.from_planar(t, poses)
    for k, ns in enumerate(to_ns(t)):
        msg = bag.odometry(ns, traj.xyz[k], traj.quat[k], np.zeros(36), float(v[k]), float(omega[k]))
        bag.put(TOPICS["odometry"], ROLES["odometry"], ns, msg)


def _imu(bag: _Bag, s) -> None:
    T, no_orientation = bag.T, np.array([-1.0] + [0.0] * 8)
    for k, t in enumerate(to_ns(s.t)):
        msg = T[ROLES["imu"]](
            header=bag.header(t, "imu"),
            orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
            orientation_covariance=no_orientation,
            angular_velocity=bag.vec(s["gyro"][k]),
            angular_velocity_covariance=np.zeros(9),
            linear_acceleration=bag.vec(s["accel"][k]),
            linear_acceleration_covariance=np.zeros(9),
        )
        bag.put(TOPICS["imu"], ROLES["imu"], t, msg)


def _gnss(bag: _Bag, s) -> None:
    T, msgtype = bag.T, ROLES["gnss"]
    cov = s.fields.get("cov")
    kind = T[msgtype].COVARIANCE_TYPE_KNOWN if cov is not None else T[msgtype].COVARIANCE_TYPE_UNKNOWN
    lat, lon = np.degrees(s["lat"]), np.degrees(s["lon"])
    for k, t in enumerate(to_ns(s.t)):
        msg = T[msgtype](
            header=bag.header(t, "gnss"),
            status=T["sensor_msgs/msg/NavSatStatus"](status=0, service=1),
            latitude=float(lat[k]),
            longitude=float(lon[k]),
            altitude=float(s["h"][k]),
            position_covariance=np.zeros(9) if cov is None else np.asarray(cov[k], dtype=float).ravel(),
            position_covariance_type=kind,
        )
        bag.put(TOPICS["gnss"], msgtype, t, msg)


def _poses(bag: _Bag, traj: Trajectory) -> None:
    for k, t in enumerate(to_ns(traj.t)):
        msg = bag.T[ROLES["groundtruth"]](
            header=bag.header(t, "map"), pose=bag.pose(traj.xyz[k], traj.quat[k])
        )
        bag.put(TOPICS["groundtruth"], ROLES["groundtruth"], t, msg)


def write_estimate_bag(run_folder, path, ros2: bool = False) -> Path:
    """A run folder's estimate.tum as ``/estimate/path`` (nav_msgs/Path) and ``/estimate/odom``
    (nav_msgs/Odometry, with estimate.npz's pose covariance where its ``cov_labels`` name pose axes)."""
    folder, path = Path(run_folder), Path(path)
    est = read_tum(folder / "estimate.tum")
    covs = _pose_covariances(folder / "estimate.npz", est)
    ns = to_ns(est.t)
    with _Bag(path, ros2) as bag:
        stamped = [
            bag.T["geometry_msgs/msg/PoseStamped"](header=bag.header(t, "map"), pose=bag.pose(p, q))
            for t, p, q in zip(ns, est.xyz, est.quat, strict=True)
        ]
        last = int(ns[-1]) if len(ns) else 0
        path_msg = bag.T["nav_msgs/msg/Path"](header=bag.header(last, "map"), poses=stamped)
        bag.put("/estimate/path", "nav_msgs/msg/Path", last, path_msg)
        for k, t in enumerate(ns):
            bag.put("/estimate/odom", ROLES["odometry"], t, bag.odometry(t, est.xyz[k], est.quat[k], covs[k]))
    return path


def _pose_covariances(npz: Path, est: Trajectory) -> np.ndarray:
    """(N, 6, 6) ROS pose covariances (x, y, z, roll, pitch, yaw) from estimate.npz; zero where absent."""
    out = np.zeros((len(est), 6, 6))
    if not npz.is_file():
        return out
    with np.load(npz) as data:
        if "cov" not in data or "cov_labels" not in data or len(data["t"]) != len(est):
            return out
        labels = [str(x) for x in data["cov_labels"]]
        cov = np.asarray(data["cov"], dtype=float)
    idx = [(i, COV_AXES[name]) for i, name in enumerate(labels) if name in COV_AXES]
    src, dst, rows = [i for i, _ in idx], [j for _, j in idx], np.arange(len(est))
    out[np.ix_(rows, dst, dst)] = cov[np.ix_(rows, src, src)]
    return out
