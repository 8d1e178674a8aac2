"""Alignment: Umeyama recovers a known Sim(3); the planar SE(2) closed form recovers a known planar transform,
only rotates about z, and is the least-squares optimum."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize
from scipy.spatial.transform import Rotation

from locmap.data.trajectory import Trajectory
from locmap.errors import GeometryError, InputError
from locmap.evaluation.align import Alignment, align, se2_alignment, umeyama


def planar_rotation(theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_umeyama_recovers_a_known_sim3():
    rng = np.random.default_rng(0)
    for _ in range(5):
        src = rng.normal(size=(40, 3))
        R = Rotation.random(random_state=rng).as_matrix()
        t, s = rng.normal(scale=5.0, size=3), rng.uniform(0.2, 5.0)
        R_hat, t_hat, s_hat = umeyama(src, s * src @ R.T + t, with_scale=True)
        assert np.allclose(R_hat, R, atol=1e-12) and np.allclose(t_hat, t, atol=1e-11)
        assert s_hat == pytest.approx(s, rel=1e-12)
        R_hat, t_hat, s_hat = umeyama(src, src @ R.T + t)
        assert np.allclose(R_hat, R, atol=1e-12) and np.allclose(t_hat, t, atol=1e-11) and s_hat == 1.0


def test_umeyama_returns_a_rotation_for_mirrored_points():
    rng = np.random.default_rng(1)
    src = rng.normal(size=(30, 3))
    R, _, _ = umeyama(src, src * [1.0, 1.0, -1.0])
    assert np.linalg.det(R) == pytest.approx(1.0) and np.allclose(R.T @ R, np.eye(3))


def test_umeyama_rejects_degenerate_points():
    line = np.outer(np.arange(10.0), [1.0, 2.0, 3.0])
    with pytest.raises(GeometryError):
        umeyama(line, line + 1.0)
    with pytest.raises(InputError, match="dst"):
        umeyama(np.zeros((5, 3)), np.zeros((5, 2)))


def test_se2_aligns_a_moved_planar_trajectory_back_exactly():
    rng = np.random.default_rng(2)
    poses = np.column_stack([np.cumsum(rng.normal(size=(60, 2)), axis=0), rng.uniform(-np.pi, np.pi, 60)])
    ref = Trajectory.from_planar(np.arange(60.0), poses)
    theta, shift = 2.5, np.array([10.0, -3.0])
    moved = poses.copy()
    moved[:, :2] = poses[:, :2] @ planar_rotation(theta)[:2, :2].T + shift
    moved[:, 2] += theta
    est = Trajectory.from_planar(ref.t, moved)
    aligned, alignment = align(ref, est, "se2")
    inverse = planar_rotation(-theta)
    assert np.allclose(alignment.R, inverse, atol=1e-12)
    assert np.allclose(alignment.t, np.append(-inverse[:2, :2] @ shift, 0.0), atol=1e-12)
    assert np.allclose(aligned.xyz, ref.xyz, atol=1e-10)
    assert np.allclose(np.exp(1j * aligned.planar[:, 2]), np.exp(1j * poses[:, 2]), atol=1e-12)


def test_se2_only_rotates_about_z_and_is_the_least_squares_optimum():
    rng = np.random.default_rng(3)
    src = rng.normal(scale=3.0, size=(100, 3))
    R3 = Rotation.from_euler("xyz", [0.3, -0.2, 1.0]).as_matrix()
    dst = src @ R3.T + [1.0, 2.0, 3.0] + rng.normal(scale=0.1, size=(100, 3))
    R, t = se2_alignment(src, dst)
    assert np.array_equal(R[2], [0.0, 0.0, 1.0]) and np.array_equal(R[:, 2], [0.0, 0.0, 1.0]) and t[2] == 0.0

    def cost(p):
        return np.sum((src[:, :2] @ planar_rotation(p[0])[:2, :2].T + p[1:] - dst[:, :2]) ** 2)

    best = minimize(cost, np.zeros(3), method="BFGS", options={"gtol": 1e-10})
    assert np.allclose(planar_rotation(best.x[0]), R, atol=1e-6) and np.allclose(best.x[1:], t[:2], atol=1e-6)
    assert cost(np.r_[np.arctan2(R[1, 0], R[0, 0]), t[:2]]) <= best.fun + 1e-9


def test_se2_rejects_points_without_spread():
    with pytest.raises(GeometryError):
        se2_alignment(np.ones((5, 3)), np.ones((5, 3)))


def test_alignment_moves_orientations_and_checks_its_arguments():
    rng = np.random.default_rng(4)
    traj = Trajectory(np.arange(5.0), rng.normal(size=(5, 3)), Rotation.random(5, random_state=rng).as_quat())
    R = Rotation.random(random_state=rng).as_matrix()
    moved = Alignment("sim3", R, np.array([1.0, 2.0, 3.0]), 2.0).apply(traj)
    assert np.allclose(moved.matrices[:, :3, :3], R @ traj.rotations)
    assert np.allclose(moved.xyz, 2.0 * traj.xyz @ R.T + [1.0, 2.0, 3.0])
    with pytest.raises(InputError, match="align method"):
        align(traj, traj, "sim2")
    with pytest.raises(InputError, match="associated"):
        align(traj, traj[:3], "se3")
