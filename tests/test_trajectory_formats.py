"""TUM and KITTI files: exact round trips, agreement with evo's readers, file:line errors, atomic writes."""

from __future__ import annotations

import os

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from conftest import reference
from locmap.data.formats.kitti import read_kitti, write_kitti
from locmap.data.formats.tum import read_tum, write_tum
from locmap.data.trajectory import Trajectory
from locmap.errors import FormatError, SettingsError


@pytest.fixture
def traj():
    rng = np.random.default_rng(0)
    t = 1305031102.0 + np.cumsum(rng.uniform(0.01, 0.05, 50))
    quat = Rotation.random(50, random_state=rng).as_quat(scalar_first=True)
    return Trajectory(t, rng.normal(scale=10.0, size=(50, 3)), quat)


def test_tum_round_trip_is_exact(tmp_path, traj):
    path = tmp_path / "est.txt"
    write_tum(path, traj)
    back = read_tum(path)
    assert np.array_equal(back.t, traj.t) and np.array_equal(back.xyz, traj.xyz)
    assert np.allclose(back.quat, traj.quat, rtol=0, atol=1e-15)
    first = path.read_text().splitlines()[1].split()
    assert float(first[7]) == traj.quat[0, 0]  # qw is written last


def test_kitti_round_trip(tmp_path, traj):
    path, times = tmp_path / "poses.txt", tmp_path / "times.txt"
    write_kitti(path, traj, times_path=times)
    back = read_kitti(path, times)
    assert np.array_equal(back.t, traj.t) and np.array_equal(back.xyz, traj.xyz)
    assert np.allclose(back.matrices, traj.matrices, rtol=0, atol=1e-14)
    assert np.array_equal(read_kitti(path).t, np.arange(50.0))
    assert np.array_equal(read_kitti(path, traj.t + 1.0).t, traj.t + 1.0)


def test_readers_agree_with_evo(data):
    fi = reference("evo.tools.file_interface")
    d = data / "trajectories"
    ours, theirs = (
        read_tum(d / "freiburg1_xyz-groundtruth.txt"),
        fi.read_tum_trajectory_file(str(d / "freiburg1_xyz-groundtruth.txt")),
    )
    assert np.array_equal(ours.t, theirs.timestamps) and np.array_equal(ours.xyz, theirs.positions_xyz)
    q = theirs.orientations_quat_wxyz
    assert np.allclose(ours.quat, q / np.linalg.norm(q, axis=1, keepdims=True), rtol=0, atol=1e-15)
    ours = read_kitti(d / "KITTI_00_gt.txt", d / "KITTI_00_gt_times.txt")
    theirs = np.array(fi.read_kitti_poses_file(str(d / "KITTI_00_gt.txt")).poses_se3)
    assert len(ours) == 4541 and ours.t[1] == pytest.approx(0.1037359)
    assert np.array_equal(ours.xyz, theirs[:, :3, 3])
    assert np.allclose(ours.rotations, theirs[:, :3, :3], rtol=0, atol=1e-6)  # files print 7 digits


@pytest.mark.parametrize(
    "line, message",
    [
        ("1.0 2.0 3.0 4.0 0 0 0", "expected 8 numbers"),
        ("1.0 2.0 3.0 4.0 0 0 0 1 9", "expected 8 numbers"),
        ("1.0 2.0 x3 4.0 0 0 0 1", "'x3'"),
        ("1.0 2.0 nan 4.0 0 0 0 1", "non-finite"),
        ("1.0 2.0 3.0 4.0 0 0 0 2", "norm 2"),
    ],
)
def test_malformed_tum_names_file_and_line(tmp_path, line, message):
    path = tmp_path / "bad.txt"
    path.write_text("# t tx ty tz qx qy qz qw\n0.5 0 0 0 0 0 0 1\n\n" + line + "\n")
    with pytest.raises(FormatError, match=message) as err:
        read_tum(path)
    assert str(err.value).startswith(f"{path}:4: ") and err.value.line == 4


def test_malformed_kitti_names_file_and_line(tmp_path):
    good = " ".join(map(str, np.eye(4)[:3].ravel()))
    path = tmp_path / "bad.txt"
    path.write_text(f"{good}\n{good}\n" + " ".join(map(str, (2 * np.eye(4))[:3].ravel())) + "\n")
    with pytest.raises(FormatError, match=rf"^{path}:3: .*not a rotation"):
        read_kitti(path)
    path.write_text(f"{good}\n{good} 1\n")
    with pytest.raises(FormatError, match=rf"^{path}:2: expected 12 numbers"):
        read_kitti(path)
    path.write_text(f"{good}\n{good}\n")
    times = tmp_path / "times.txt"
    times.write_text("0.0\n")
    with pytest.raises(FormatError, match=rf"^{times}: holds 1 times but .* holds 2 poses"):
        read_kitti(path, times)
    empty = tmp_path / "empty.txt"
    empty.write_text("# only a comment\n\n")
    with pytest.raises(FormatError, match=rf"^{empty}: no data lines"):
        read_tum(empty)
    with pytest.raises(FormatError, match="cannot read"):
        read_tum(tmp_path / "missing.txt")


def test_writing_is_atomic(tmp_path, traj, monkeypatch):
    path = tmp_path / "est.txt"
    write_tum(path, traj)
    before = path.read_text()

    def fail(*args):
        raise OSError("disk full")

    monkeypatch.setattr(os, "fsync", fail)
    with pytest.raises(OSError, match="disk full"):
        write_tum(path, traj[:3])
    assert path.read_text() == before and os.listdir(tmp_path) == ["est.txt"]
    monkeypatch.undo()
    with pytest.raises(SettingsError, match="cannot write"):
        write_tum(tmp_path / "no" / "such" / "dir.txt", traj)
