"""Trajectory: indexing, matrices, interpolation, path length, and timestamp association (evo's rule)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from conftest import reference
from locmap.data.trajectory import Trajectory, associate
from locmap.errors import InputError


def random_trajectory(rng, n=20, t0=0.0):
    t = t0 + np.cumsum(rng.uniform(0.05, 0.15, n))
    quat = Rotation.random(n, random_state=rng).as_quat(scalar_first=True)
    return Trajectory(t, rng.normal(size=(n, 3)), quat)


def test_indexing_returns_trajectories():
    traj = random_trajectory(np.random.default_rng(0))
    assert len(traj[3]) == 1 and traj[3].t[0] == traj.t[3]
    assert np.array_equal(traj[-1].xyz, traj.xyz[-1:])
    assert np.array_equal(traj[2:5].t, traj.t[2:5])
    assert np.array_equal(traj[traj.t > traj.t[10]].t, traj.t[11:])
    assert np.array_equal(traj[[4, 1]].quat, traj.quat[[4, 1]])


def test_matrices_round_trip_and_rotation_convention():
    traj = random_trajectory(np.random.default_rng(1))
    T = traj.matrices
    assert T.shape == (20, 4, 4) and np.allclose(T[:, 3], [0, 0, 0, 1])
    # R rotates body vectors into the world: the body x axis of a 90-degree yaw points along world y
    yaw = Trajectory.from_planar([0.0], [[1.0, 2.0, np.pi / 2]])
    assert np.allclose(yaw.matrices[0] @ [1, 0, 0, 1], [1.0, 3.0, 0.0, 1.0])
    back = Trajectory.from_matrices(traj.t, T)
    assert np.allclose(back.matrices, T, atol=1e-12)
    assert np.allclose(Trajectory.from_matrices(traj.t, T[:, :3]).xyz, traj.xyz)


def test_from_matrices_rejects_non_rotations():
    T = np.tile(np.eye(4), (3, 1, 1))
    T[1, :3, :3] = np.diag([1.0, 1.0, -1.0])
    with pytest.raises(InputError, match=r"T\[1\]"):
        Trajectory.from_matrices(np.arange(3.0), T)
    T[1, :3, :3] = 1.1 * np.eye(3)
    with pytest.raises(InputError, match=r"T\[1\]"):
        Trajectory.from_matrices(np.arange(3.0), T)
    with pytest.raises(InputError, match="shape"):
        Trajectory.from_matrices(np.arange(3.0), np.zeros((3, 3, 3)))


def test_path_length_of_a_square():
    xy = np.array([[0, 0], [2, 0], [2, 2], [0, 2], [0, 0]], dtype=float)
    traj = Trajectory.from_planar(np.arange(5.0), np.column_stack([xy, np.zeros(5)]))
    assert traj.path_length == pytest.approx(8.0)
    assert np.allclose(traj.distances, [0, 2, 4, 6, 8])


def test_interpolate_linear_position_and_slerp_rotation():
    poses = np.array([[0.0, 0.0, 3.0], [2.0, -4.0, -3.0]])  # yaw from 3 to -3 rad: shortest way crosses pi
    traj = Trajectory.from_planar([1.0, 3.0], poses)
    mid = traj.interpolate([1.5, 2.0, 3.0])
    assert np.allclose(mid.xyz[:, :2], [[0.5, -1.0], [1.0, -2.0], [2.0, -4.0]])
    step = 2 * np.pi - 6.0  # the short way from 3 to -3
    expected = np.array([3.0 + 0.25 * step, 3.0 + 0.5 * step, -3.0])
    assert np.allclose(np.exp(1j * mid.planar[:, 2]), np.exp(1j * expected))  # compared on the circle
    # a general 3-D rotation: halfway is the rotation by half the relative rotation vector
    rng = np.random.default_rng(2)
    q = Rotation.random(2, random_state=rng)
    traj = Trajectory([0.0, 1.0], np.zeros((2, 3)), q.as_quat(scalar_first=True))
    half = q[0] * Rotation.from_rotvec(0.5 * (q[0].inv() * q[1]).as_rotvec())
    got = Rotation.from_quat(traj.interpolate([0.5]).quat, scalar_first=True)
    assert (got.inv() * half).magnitude()[0] < 1e-12


def test_interpolate_refuses_times_outside_its_span():
    traj = random_trajectory(np.random.default_rng(3))
    assert np.array_equal(traj.covers([traj.t[0] - 1e-9, traj.t[5], traj.t[-1]]), [False, True, True])
    with pytest.raises(InputError, match="outside"):
        traj.interpolate([traj.t[0], traj.t[-1] + 0.01])


def test_associate_with_tolerance():
    t_ref = np.arange(0.0, 10.0, 0.1)
    t_est = t_ref[::3] + np.array([0.004, -0.009, 0.02, 0.0] * 9)[: len(t_ref[::3])]
    ref = Trajectory.from_planar(t_ref, np.zeros((len(t_ref), 3)))
    est = Trajectory.from_planar(t_est, np.zeros((len(t_est), 3)))
    r, e = associate(ref, est, max_diff=0.01)
    assert len(r) == len(e) == 34 - 8  # every fourth estimate, from the third, is 20 ms off
    assert np.all(np.abs(r.t - e.t) <= 0.01) and np.array_equal(e.t, t_est[np.arange(34) % 4 != 2])
    r, e = associate(ref, est, max_diff=0.05)
    assert len(r) == 34 and np.allclose(r.t, t_ref[::3])
    # an offset shifts the estimate's clock for matching; both keep their own times
    r, e = associate(ref, Trajectory.from_planar(t_est - 5.0, np.zeros((34, 3))), 0.01, offset=5.0)
    assert len(r) == 34 - 8 and np.array_equal(e.t, t_est[np.arange(34) % 4 != 2] - 5.0)
    assert np.all(np.abs(e.t + 5.0 - r.t) <= 0.01)
    with pytest.raises(InputError, match="no matching"):
        associate(ref, est[:1], max_diff=0.01, offset=100.0)


def test_associate_equals_evo():
    reference("evo")
    from evo.core import sync
    from evo.core.trajectory import PoseTrajectory3D

    rng = np.random.default_rng(4)
    for n_ref, n_est in ((200, 60), (60, 200), (100, 100)):
        t_ref = np.sort(rng.uniform(0, 10, n_ref)).round(2)  # rounding makes duplicates and exact ties
        t_est = np.sort(rng.uniform(-1, 11, n_est)).round(2)
        ref = Trajectory(t_ref, rng.normal(size=(n_ref, 3)), np.tile([1.0, 0, 0, 0], (n_ref, 1)))
        est = Trajectory(t_est, rng.normal(size=(n_est, 3)), np.tile([1.0, 0, 0, 0], (n_est, 1)))
        for max_diff, offset in ((0.01, 0.0), (0.03, 0.02)):
            r, e = associate(ref, est, max_diff, offset)
            er, ee = sync.associate_trajectories(
                PoseTrajectory3D(ref.xyz, ref.quat, ref.t),
                PoseTrajectory3D(est.xyz, est.quat, est.t),
                max_diff=max_diff,
                offset_2=offset,
            )
            assert np.array_equal(r.t, er.timestamps) and np.array_equal(e.t, ee.timestamps)
            assert np.array_equal(r.xyz, er.positions_xyz) and np.array_equal(e.xyz, ee.positions_xyz)
