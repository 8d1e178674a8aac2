"""ROS bags: real-log excerpts written with rosbags' writers read back into the same Recordings.

Float64 message fields (poses, IMU vectors, fix coordinates, times through integer nanoseconds) must come
back to 1e-9; LaserScan's angles and ranges are float32 in the message, so they come back to float32's
rounding, |x - x32| <= 2^-24 |x|.
"""

from __future__ import annotations

import numpy as np
import pytest

from locmap.data.datasets import detect_format, load_recording
from locmap.data.formats.rosbag import read_bag
from locmap.data.formats.rosbag_write import write_bag, write_estimate_bag
from locmap.data.recording import Recording, Stream
from locmap.errors import FormatError, SettingsError

rosbags = pytest.importorskip("rosbags")
F32 = 2.0**-24
FORMATS = [pytest.param(False, id="ros1"), pytest.param(True, id="ros2")]


def _bag(tmp_path, ros2: bool, name: str):
    return tmp_path / (f"{name}.bag2" if ros2 else f"{name}.bag")


@pytest.fixture(scope="module")
def intel(data):
    """The first 60 scans of the Intel log."""
    from locmap.data.loaders.carmen import load_carmen

    rec = load_carmen(data / "carmen" / "intel-corrected.log.gz")
    t = rec["scans"].t
    return rec.between(t[0], t[60])


@pytest.fixture(scope="module")
def rover(data):
    """The planetary rover: IMU, receiver fixes, reference pose."""
    from locmap.data.loaders.planetary import load_planetary

    return load_planetary(data / "imu_gnss" / "canadian_planetary_run3")


@pytest.fixture(scope="module")
def planetary(rover):
    """Its first 30 s."""
    return rover.excerpt(0.0, 30.0)


def _close_f32(a, b):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape
    assert np.all(np.abs(a - b) <= F32 * np.abs(a))


def _same_truth(a, b):
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_allclose(b.xyz, a.xyz, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.quat, a.quat, rtol=0, atol=1e-9)


@pytest.mark.parametrize("ros2", FORMATS)
def test_intel_round_trip(intel, tmp_path, ros2):
    path = _bag(tmp_path, ros2, "intel")
    skipped = write_bag(intel, path, ros2=ros2)
    assert skipped == ["odometry_pose"]  # the logged poses: only the raw increments go to /odom
    assert detect_format(path) == "rosbag"
    back = load_recording(path)
    a, b = intel["scans"], back["scans"]
    assert len(b) == 60
    np.testing.assert_array_equal(b.t, a.t)
    np.testing.assert_array_equal(b.offsets, a.offsets)
    for name in ("angle_min", "angle_increment", "ranges"):
        _close_f32(a[name], b[name])
    np.testing.assert_allclose(b["odometry_increment"], a["odometry_increment"], rtol=0, atol=1e-9)
    _same_truth(intel.groundtruth, back.groundtruth)
    # the odometry stream: the increments composed, so its consecutive relative poses are the increments
    inc = back["increments"]
    np.testing.assert_allclose(inc["dtheta"], a["odometry_increment"][1:, 2], rtol=0, atol=1e-9)
    np.testing.assert_allclose(
        np.abs(inc["distance"]), np.hypot(*a["odometry_increment"][1:, :2].T), atol=1e-9
    )


@pytest.mark.parametrize("ros2", FORMATS)
def test_planetary_round_trip(planetary, tmp_path, ros2):
    path = _bag(tmp_path, ros2, "rover")
    assert write_bag(planetary, path, ros2=ros2) == ["gnss_synthetic"]
    back = read_bag(path)
    for name in ("imu", "gnss"):
        np.testing.assert_array_equal(back[name].t, planetary[name].t)
    for name in ("accel", "gyro"):
        np.testing.assert_array_equal(back["imu"][name], planetary["imu"][name])
    g, h = planetary["gnss"], back["gnss"]
    np.testing.assert_allclose(h["lat"], g["lat"], rtol=0, atol=1e-15)  # through degrees: a few ulp
    np.testing.assert_allclose(h["lon"], g["lon"], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(h["h"], g["h"])
    np.testing.assert_allclose(h["xyz"], g["xyz"], rtol=0, atol=1e-6)
    assert "cov" not in h.fields
    _same_truth(planetary.groundtruth, back.groundtruth)
    assert back.metadata["synthetic_lever_arm_m"] == planetary.metadata["synthetic_lever_arm_m"]
    assert back.metadata["imu_clock"] == planetary.metadata["imu_clock"]


def test_gnss_ins_same_metrics(rover, tmp_path):
    """gnss-ins on the rover's ROS 2 bag gives the metrics of the run on the loaded excerpt (the IMU clock
    offset given, which skips its slow estimate; the lever arm chosen between the signs of the stated one,
    which the bag's metadata topic carries)."""
    from locmap.pipelines import runner
    from locmap.pipelines.gnss_ins import PIPELINE

    planetary = rover.excerpt(0.0, 40.0)  # the rover starts moving after 30 s
    write_bag(planetary, tmp_path / "rover.bag2", ros2=True)
    settings = {"outages": [[20.0, 10.0]], "imu_clock_offset": 0.0}
    m0 = runner.run(PIPELINE, planetary, settings, tmp_path / "a", dataset="planetary3", report=False)
    m1 = runner.run(
        PIPELINE, read_bag(tmp_path / "rover.bag2"), settings, tmp_path / "b", dataset="p", report=False
    )
    assert m1["lever_arm_m"] == m0["lever_arm_m"]
    for key in ("ate_rmse_m", "horizontal_rmse_m", "rotation_rmse_rad", "nees_mean", "gnss_nis_mean"):
        assert abs(m1[key] - m0[key]) <= 1e-9 * max(1.0, abs(m0[key])), key


def test_topic_choice_errors(intel, tmp_path):
    path = tmp_path / "intel.bag"
    write_bag(intel, path)
    with pytest.raises(FormatError, match=r"intel\.bag.*no topic '/laser'"):
        read_bag(path, {"scans": "/laser"})
    with pytest.raises(FormatError, match="needs sensor_msgs/msg/Imu"):
        read_bag(path, {"imu": "/scan"})
    with pytest.raises(SettingsError, match="unknown topic role"):
        read_bag(path, {"laser": "/scan"})
    assert set(read_bag(path, {"scans": "/scan"}).streams) == {"scans", "odometry", "increments"}


def test_not_a_bag(tmp_path):
    (tmp_path / "fake.bag").write_text("not a bag\n")
    with pytest.raises(FormatError, match=r"fake\.bag: not a readable ROS bag"):
        load_recording(tmp_path / "fake.bag")


def test_several_topics_of_a_type_need_a_choice(tmp_path):
    """Two Imu topics: automatic choice refuses, naming both; --topic picks one."""
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    T = store.types
    path = tmp_path / "two.bag"
    with Writer(path) as w:
        for topic, az in (("/imu_a", 1.0), ("/imu_b", 2.0)):
            conn = w.add_connection(topic, "sensor_msgs/msg/Imu", typestore=store)
            stamp = T["builtin_interfaces/msg/Time"](sec=5, nanosec=250_000_000)
            v = T["geometry_msgs/msg/Vector3"]
            msg = T["sensor_msgs/msg/Imu"](
                header=T["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id="imu"),
                orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
                orientation_covariance=np.zeros(9),
                angular_velocity=v(x=0.0, y=0.0, z=0.0),
                angular_velocity_covariance=np.zeros(9),
                linear_acceleration=v(x=0.0, y=0.0, z=az),
                linear_acceleration_covariance=np.zeros(9),
            )
            w.write(conn, 5_250_000_000, store.serialize_ros1(msg, "sensor_msgs/msg/Imu"))
    with pytest.raises(SettingsError, match=r"\['/imu_a', '/imu_b'\].*--topic imu=NAME"):
        read_bag(path)
    rec = read_bag(path, {"imu": "/imu_b"})
    assert rec["imu"].t.tolist() == [5.25]
    assert rec["imu"]["accel"].tolist() == [[0.0, 0.0, 2.0]]


def _scans_as_float32(rec: Recording) -> Recording:
    """``rec`` with its scans' angles and ranges rounded to float32, as a LaserScan carries them."""
    s = rec["scans"]
    fields = {
        k: v.astype(np.float32).astype(float) if k.startswith("angle") else v for k, v in s.fields.items()
    }
    ranges = {"ranges": s["ranges"].astype(np.float32).astype(float)}
    scans = Stream(s.t, fields, ranges, s.offsets)
    return Recording(
        rec.name, {**rec.streams, "scans": scans}, groundtruth=rec.groundtruth, metadata=rec.metadata
    )


def test_laser_odometry_same_metrics_and_estimate_bag(intel, tmp_path):
    """laser-odometry on the bag gives the metrics of the run on the log excerpt whose scans are rounded to
    float32 as LaserScan holds them; its estimate goes to a bag for RViz."""
    import json

    from rosbags.highlevel import AnyReader

    from locmap.cli import main
    from locmap.pipelines import runner
    from locmap.pipelines.laser_odometry import PIPELINE

    write_bag(intel, tmp_path / "intel.bag")
    m0 = runner.run(PIPELINE, _scans_as_float32(intel), {}, tmp_path / "a", dataset="intel", report=False)
    run = ["run", "laser-odometry", "--dataset", str(tmp_path / "intel.bag"), "--out", str(tmp_path / "b")]
    assert main([*run, "--no-report"]) == 0
    m1 = json.loads((tmp_path / "b" / "metrics.json").read_text())
    for key in ("ate_rmse_m", "heading_rmse_rad", "path_length_m"):
        assert abs(m1[key] - m0[key]) <= 1e-9, key
    out = write_estimate_bag(tmp_path / "a", tmp_path / "estimate.bag")
    est = np.load(tmp_path / "a" / "estimate.npz")
    with AnyReader([out]) as reader:
        msgs = {
            c.topic: [reader.deserialize(r, c.msgtype) for c, _, r in reader.messages([c])]
            for c in reader.connections
        }
    (path_msg,) = msgs["/estimate/path"]
    assert len(path_msg.poses) == len(est["t"]) == len(msgs["/estimate/odom"])
    xy = np.array([[p.pose.position.x, p.pose.position.y] for p in path_msg.poses])
    np.testing.assert_allclose(xy, est["mean"][:, :2], atol=1e-9)
    labels = [str(x) for x in est["cov_labels"]]
    i, j = labels.index("x"), labels.index("theta")
    cov = np.array([o.pose.covariance.reshape(6, 6) for o in msgs["/estimate/odom"]])
    np.testing.assert_allclose(cov[:, 0, 5], est["cov"][:, i, j], atol=1e-12)
    np.testing.assert_allclose(cov[:, 5, 5], est["cov"][:, j, j], atol=1e-12)


def test_cli_convert_both_ways(intel, tmp_path):
    """recording folder -> ROS 1 bag -> recording folder through ``locmap datasets convert``, and a run
    folder's estimate to a ROS 2 bag."""
    from rosbags.highlevel import AnyReader

    from locmap.cli import main
    from locmap.data.disk import read_recording, write_recording
    from locmap.data.formats.tum import write_tum

    write_recording(intel, tmp_path / "rec")
    bag = tmp_path / "intel.bag"
    assert main(["datasets", "convert", str(tmp_path / "rec"), str(bag)]) == 0
    assert main(["datasets", "convert", str(tmp_path / "rec"), str(bag)]) == 2  # exists, no --force
    assert main(["datasets", "convert", str(bag), str(tmp_path / "back"), "--topic", "scans=/scan"]) == 0
    back = read_recording(tmp_path / "back")
    np.testing.assert_array_equal(back["scans"].t, intel["scans"].t)
    _close_f32(intel["scans"]["ranges"], back["scans"]["ranges"])
    assert main(["datasets", "convert", str(bag), str(tmp_path / "x"), "--topic", "scans"]) == 2
    run = tmp_path / "run"  # a run folder holding only an estimate (no estimate.npz: zero covariance)
    run.mkdir()
    write_tum(run / "estimate.tum", intel.groundtruth)
    assert main(["datasets", "convert", str(run), str(tmp_path / "est"), "--ros2"]) == 0
    with AnyReader([tmp_path / "est"]) as reader:
        topics = {c.topic: c.msgcount for c in reader.connections}
        odom = [
            reader.deserialize(r, c.msgtype) for c, _, r in reader.messages() if c.topic == "/estimate/odom"
        ]
    assert topics == {"/estimate/path": 1, "/estimate/odom": 60}
    xy = np.array([[o.pose.pose.position.x, o.pose.pose.position.y] for o in odom])
    np.testing.assert_allclose(xy, intel.groundtruth.xyz[:, :2], rtol=0, atol=1e-9)
    assert not np.any([o.pose.covariance for o in odom])
