"""The simulated 3-D LiDAR: ray casting against closed forms, the beam pattern, range noise as configured,
motion distortion, and 3-D ICP recovering a known motion at 70 000-point scale."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from locmap.data.sim_lidar import BeamPattern, Box, Plane, cast, lidar_scan, room_scene
from locmap.geometry import se3
from locmap.registration import icp, voxel_downsample

ROOM = Box((-6.0, -4.0, 0.0), (6.0, 4.0, 3.0))


def pose(xyz, rotvec_deg=(0.0, 0.0, 0.0)) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(np.radians(rotvec_deg)).as_matrix()
    T[:3, 3] = xyz
    return T


def test_cast_matches_closed_forms():
    plane = Plane((5.0, 0.0, 0.0), (1.0, 0.0, 0.0))
    box = Box((-1.0, -1.0, -1.0), (1.0, 1.0, 1.0))
    a = np.radians(60.0)
    o = np.array([[0.0, 0, 0], [0, 0, 0], [-10, 0, 0], [0, 0, 0], [-10, 5, 0], [0, 0, 0]])
    d = np.array([[1.0, 0, 0], [np.cos(a), np.sin(a), 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [-1, 0, 0]])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    np.testing.assert_allclose(cast(o[:2], d[:2], [plane], []), [5.0, 10.0])  # 5 / cos 60
    r = cast(o[2:], d[2:], [], [box])
    np.testing.assert_allclose(r, [9.0, np.sqrt(2.0), np.inf, 1.0])  # outside, inside (edge), miss, inside
    both = cast(o[:1], d[:1], [plane], [box])  # the nearer surface wins
    assert both[0] == pytest.approx(1.0)
    assert np.isinf(cast(o[:1], d[:1], [plane], [], max_range=4.0)[0])


def test_pattern_and_noise():
    pattern = BeamPattern(rings=16, columns=360, elevation_deg=(-15.0, 15.0), max_range=50.0)
    dirs = pattern.directions()
    assert dirs.shape == (360, 16, 3)
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=-1), 1.0)
    np.testing.assert_allclose(np.degrees(np.arcsin(dirs[0, [0, -1], 2])), [-15.0, 15.0])
    T = pose([0.5, -0.3, 1.2], (0, 0, 20))
    clean = lidar_scan([], [ROOM], T, pattern)
    assert len(clean) == 360 * 16  # inside a closed room every beam returns
    world = se3.transform_points(T, clean)
    to_wall = np.min(np.abs(np.concatenate([world - ROOM.lo, world - ROOM.hi], axis=1)), axis=1)
    assert np.max(to_wall) < 1e-9
    sigma = 0.02
    noisy = lidar_scan([], [ROOM], T, pattern, range_std=sigma, rng=np.random.default_rng(1))
    dr = np.linalg.norm(noisy, axis=1) - np.linalg.norm(clean, axis=1)
    n = len(dr)  # sample std within 5 standard errors (sigma / sqrt(2 n)) of sigma
    assert abs(np.std(dr) - sigma) < 5 * sigma / np.sqrt(2 * n) and abs(np.mean(dr)) < 5 * sigma / np.sqrt(n)


def test_motion_distortion_casts_each_column_from_its_pose():
    pattern = BeamPattern(rings=8, columns=100)
    T0, T1 = pose([0.0, 0.0, 1.0]), pose([1.0, 0.5, 1.0], (0, 0, 10))
    moving = lidar_scan([], [ROOM], T0, pattern, T_end=T1).reshape(100, 8, 3)
    first = lidar_scan([], [ROOM], T0, pattern).reshape(100, 8, 3)[0]  # column 0 is fired at T_start
    np.testing.assert_allclose(moving[0], se3.transform_points(se3.relative(T1, T0), first), atol=1e-9)
    still = lidar_scan([], [ROOM], T0, pattern, T_end=T0)
    np.testing.assert_allclose(still, lidar_scan([], [ROOM], T0, pattern), atol=1e-12)
    assert np.max(np.abs(moving.reshape(-1, 3) - still)) > 0.5  # the sweep is distorted by the motion


def test_gicp_recovers_the_motion_between_simulated_scans():
    """Two 70 400-point sweeps 0.5 m and 5 deg apart, 1 cm range noise, 0.25 m voxels, GICP from identity:
    within 0.05 deg and 1 cm of the true motion."""
    planes, boxes = room_scene()
    rng = np.random.default_rng(2)
    T_a, T_b = pose([0.0, 0.0, 1.5]), pose([0.45, 0.2, 1.5], (0, 0, 5))
    a = lidar_scan(planes, boxes, T_a, range_std=0.01, rng=rng)
    b = lidar_scan(planes, boxes, T_b, range_std=0.01, rng=rng)
    assert len(a) == len(b) == 70400
    r = icp(voxel_downsample(b, 0.25), voxel_downsample(a, 0.25), method="gicp", max_distance=1.0)
    truth = se3.relative(T_a, T_b)  # T_a_b maps b's points into a's frame
    err = se3.relative(truth, r.T)
    assert np.degrees(Rotation.from_matrix(err[:3, :3]).magnitude()) < 0.05
    assert np.linalg.norm(err[:3, 3]) < 0.01
