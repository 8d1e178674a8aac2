"""ICP on synthetic clouds with a known transform: every method in 2-D and 3-D, robust weights against
outliers, the convergence report, Jacobians against finite differences, preprocessing, argument errors."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from locmap.errors import GeometryError, InputError
from locmap.geometry.kabsch import align_points
from locmap.positioning import align_points as positioning_align_points
from locmap.registration import (
    crop_range,
    estimate_normals,
    exp_left,
    icp,
    log_left,
    pair_weights,
    point_jacobians,
    scan_points,
    voxel_downsample,
)


def _transform(d, angle, shift, axis=(0.3, -0.5, 0.8)):
    T = np.eye(d + 1)
    if d == 2:
        c, s = np.cos(angle), np.sin(angle)
        T[:2, :2] = [[c, -s], [s, c]]
    else:
        T[:3, :3] = Rotation.from_rotvec(angle * np.asarray(axis) / np.linalg.norm(axis)).as_matrix()
    T[:d, d] = shift
    return T


def _surface(d, n, rng):
    """Points on a smooth closed surface (3-D: a bumpy sphere) or curve (2-D: a bumpy circle), so that normals
    are defined everywhere and no direction is unconstrained."""
    if d == 2:
        a = np.sort(rng.uniform(0, 2 * np.pi, n))
        r = 1.0 + 0.2 * np.cos(3 * a)
        return np.column_stack([r * np.cos(a), 0.6 * r * np.sin(a)])
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    r = 1.0 + 0.15 * np.sin(3 * u[:, 0]) * np.cos(2 * u[:, 1])
    return u * r[:, None] * [1.0, 0.7, 0.5]


def _apply(T, p):
    d = p.shape[1]
    return p @ T[:d, :d].T + T[:d, d]


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("method", ["p2p", "p2plane", "gicp"])
def test_recovers_a_known_transform_from_a_distant_start(d, method):
    rng = np.random.default_rng(d)
    target = _surface(d, 4000 if d == 3 else 1500, rng)
    T_true = _transform(d, np.radians(12.0), [0.08, -0.05, 0.04][:d])
    source = _apply(np.linalg.inv(T_true), target[rng.choice(len(target), 800, replace=False)])
    r = icp(source, target, method=method, max_distance=0.5, max_iter=100)
    assert r.converged and 1 < r.iterations < 100 and r.fitness == 1.0 and r.inliers == 800
    err = log_left(T_true @ np.linalg.inv(r.T))
    assert np.max(np.abs(err)) < 1e-6 and r.inlier_rmse < 1e-6
    assert r.cov.shape == (3, 3) if d == 2 else (6, 6)


@pytest.mark.parametrize("loss, trim", [("huber", 1.0), ("cauchy", 1.0), ("geman_mcclure", 1.0), (None, 0.8)])
def test_robust_weights_and_trimming_reject_outliers(loss, trim):
    rng = np.random.default_rng(3)
    target = _surface(3, 4000, rng)
    T_true = _transform(3, np.radians(5.0), [0.03, 0.02, -0.02])
    source = _apply(np.linalg.inv(T_true), target[:500]) + rng.normal(0, 0.002, (500, 3))
    source[:100] += rng.normal(0, 0.15, (100, 3))  # 20 % outliers, up to the gate and beyond
    plain = log_left(T_true @ np.linalg.inv(icp(source, target, max_distance=0.5).T))
    r = icp(source, target, max_distance=0.5, loss=loss, trim=trim)
    err = log_left(T_true @ np.linalg.inv(r.T))
    assert np.linalg.norm(err[:3]) < 0.3 * np.linalg.norm(plain[:3])
    assert np.linalg.norm(err[:3]) < 2e-3 and np.linalg.norm(err[3:]) < np.radians(0.2)


def test_pair_weights_follow_their_formulas():
    r = np.array([0.0, 0.5, 1.0, 2.0, -4.0])
    assert np.allclose(pair_weights(r, "huber", 1.0), [1, 1, 1, 0.5, 0.25])
    assert np.allclose(pair_weights(r, "cauchy", 2.0), 1 / (1 + (r / 2) ** 2))
    assert np.allclose(pair_weights(r, "geman_mcclure", 2.0), 1 / (1 + (r / 2) ** 2) ** 2)
    assert pair_weights(r, trim=0.6).tolist() == [1, 1, 1, 0, 0]
    sigma = 1.4826 * np.median(np.abs(r))  # the default scale: the loss constant times a MAD sigma
    assert np.allclose(pair_weights(r, "cauchy"), 1 / (1 + (r / (2.3849 * sigma)) ** 2))


def test_max_iter_reached_is_reported_not_converged():
    rng = np.random.default_rng(4)
    target = _surface(3, 2000, rng)
    source = _apply(np.linalg.inv(_transform(3, 0.2, [0.1, 0, 0])), target[:300])
    r = icp(source, target, max_iter=2)
    assert r.iterations == 2 and not r.converged


@pytest.mark.parametrize("d", [2, 3])
def test_point_jacobians_match_finite_differences(d):
    rng = np.random.default_rng(5)
    p = rng.normal(size=(4, d))
    J = point_jacobians(p)
    dof, h = (3, 6)[d - 2], 1e-6
    for k in range(dof):
        step = np.zeros(dof)
        step[k] = h
        num = (_apply(exp_left(step), p) - _apply(exp_left(-step), p)) / (2 * h)
        assert np.allclose(J[:, :, k], num, atol=1e-8)
    delta = rng.normal(scale=0.3, size=dof)
    assert np.allclose(log_left(exp_left(delta)), delta)


def test_kabsch_is_shared_with_beacon_pose():
    assert positioning_align_points is align_points


def test_voxel_downsample_averages_each_cell():
    p = np.array([[0.1, 0.1, 0.1], [0.3, 0.3, 0.3], [1.2, 0.1, 0.1], [-0.1, 0.1, 0.1]])
    out = voxel_downsample(p, 0.5)
    assert sorted(map(tuple, np.round(out, 9))) == [(-0.1, 0.1, 0.1), (0.2, 0.2, 0.2), (1.2, 0.1, 0.1)]
    rng = np.random.default_rng(6)
    cloud = rng.uniform(0, 1, (20000, 3))
    thin = voxel_downsample(cloud, 0.1)
    assert len(thin) == 1000 and np.allclose(thin.mean(axis=0), cloud.mean(axis=0), atol=0.01)


def test_crop_and_scan_points():
    p = np.array([[1.0, 0, 0], [0, 3.0, 0], [0, 0, 10.0]])
    assert np.array_equal(crop_range(p, 2.0, 5.0), [[0, 3.0, 0]])
    xy = scan_points([1.0, 2.0, 80.0], -np.pi / 2, np.pi / 2, max_range=80.0)
    assert np.allclose(xy, [[0, -1], [2, 0]], atol=1e-12)


def test_normals_of_a_plane_point_to_the_sensor():
    rng = np.random.default_rng(7)
    plane = np.column_stack([rng.uniform(-1, 1, (300, 2)), np.full(300, 2.0)])
    n = estimate_normals(plane, k=8)
    assert np.allclose(n, [0, 0, -1], atol=1e-9)


def test_arguments_and_geometry_errors():
    p = np.random.default_rng(8).normal(size=(50, 3))
    with pytest.raises(InputError, match="method"):
        icp(p, p, method="p2l")
    with pytest.raises(InputError, match="backend"):
        icp(p, p, backend="open3d")
    with pytest.raises(InputError, match="loss"):
        icp(p, p, loss="tukey")
    with pytest.raises(InputError, match="trim"):
        icp(p, p, trim=0.0)
    with pytest.raises(InputError, match="init must have shape"):
        icp(p, p, init=np.eye(3))
    with pytest.raises(InputError, match="target must have shape"):
        icp(p, p[:, :2])
    with pytest.raises(GeometryError, match="within max_distance"):
        icp(p, p + 100.0, max_distance=1.0)
