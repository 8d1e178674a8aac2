"""Laser graph SLAM: edge information against finite differences of the factor's error, the seeded
false-loop injection, and robustness to 5% false loops on a simulated multi-lap run."""

from __future__ import annotations

import numpy as np
import pytest

from locmap.data.trajectory import Trajectory
from locmap.errors import InputError
from locmap.evaluation.scoring import mean_relative_error
from locmap.geometry import se2
from locmap.slam.graph import Between2D, Kernel, Values
from locmap.slam.laser_slam import LaserGraph, edge_information, false_loops, icp_to_pose_covariance


def test_edge_information_is_the_inverse_error_covariance():
    z = np.array([0.7, -0.3, 0.9])
    C = np.array([[4e-4, 1e-4, 2e-5], [1e-4, 9e-4, -3e-5], [2e-5, -3e-5, 1e-4]])
    # Jacobian of Between2D's error in the measurement z, by central differences at T_i = I, T_j = z
    values = Values(np.array([[0.0, 0.0, 0.0], z]))
    J = np.zeros((3, 3))
    for a in range(3):
        d = np.zeros(3)
        d[a] = 1e-6
        e = [
            Between2D(np.array([[0, 1]]), (z + s * d)[None], np.eye(3)[None]).linearize(values)[0][0]
            for s in (1.0, -1.0)
        ]
        J[:, a] = (e[0] - e[1]) / 2e-6
    np.testing.assert_allclose(edge_information(z, C), np.linalg.inv(J @ C @ J.T), rtol=1e-5)
    floor = np.array([0.01, 0.02, 0.003])
    np.testing.assert_allclose(
        np.linalg.inv(edge_information(z, C, floor)), J @ C @ J.T + np.diag(floor**2), rtol=1e-5, atol=1e-12
    )


def test_icp_covariance_maps_the_left_perturbation_to_pose_coordinates():
    z = np.array([1.0, 2.0, 0.4])
    cov = np.diag([1e-4, 4e-4, 1e-5])
    rng = np.random.default_rng(0)
    delta = rng.multivariate_normal(np.zeros(3), cov, 20000)
    moved = np.array([se2.compose(se2.exp(d), z) for d in delta])  # Exp(delta) T
    err = moved - z
    err[:, 2] = np.angle(np.exp(1j * err[:, 2]))
    C = icp_to_pose_covariance(z, cov)
    d = np.sqrt(np.diag(C))
    standard_error = np.sqrt((np.outer(d, d) ** 2 + C**2) / len(delta))  # of a sample covariance
    assert np.all(np.abs(np.cov(err.T) - C) < 4.0 * standard_error)


def test_false_loops_are_seeded_far_apart_and_five_percent():
    positions = np.column_stack([np.linspace(0.0, 50.0, 200), np.zeros(200)])
    loops = np.column_stack([np.arange(100, 160), np.arange(0, 60)])
    pairs, source = false_loops(loops, positions, np.random.default_rng(3))
    assert len(pairs) == len(source) == 3  # round(0.05 * 60)
    assert np.all(np.hypot(*(positions[pairs[:, 0]] - positions[pairs[:, 1]]).T) > 10.0)
    assert np.all((source >= 0) & (source < len(loops)))
    again = false_loops(loops, positions, np.random.default_rng(3))
    np.testing.assert_array_equal(pairs, again[0])
    with pytest.raises(InputError, match="10"):
        false_loops(loops, positions[:40], np.random.default_rng(0))  # 40 poses span < 10 m


def _laps(rng, laps=3, n=60):
    """Poses of a robot driving ``laps`` times around a 10 m circle, noisy odometry, and loops between
    laps with measurement noise."""
    a = np.linspace(0.0, 2 * np.pi * laps, laps * n, endpoint=False)
    truth = np.column_stack([5.0 * np.sin(a), 5.0 - 5.0 * np.cos(a), a])
    truth[:, 2] = np.angle(np.exp(1j * truth[:, 2]))
    sigma = np.array([0.02, 0.02, 0.01])
    graph = LaserGraph()
    for k in range(1, len(truth)):
        z = se2.relative(truth[k - 1], truth[k]) + rng.normal(0.0, sigma) + [0.0, 0.0, 0.004]
        graph.add_odometry(z, np.diag(sigma**2))
    loops = [(k, k + n) for k in range(0, len(truth) - n, 2)]
    for j, i in loops:
        graph.add_loop(j, i, se2.relative(truth[j], truth[i]) + rng.normal(0.0, 0.01, 3), np.eye(3) * 1e-4)
    return truth, graph, loops


def _ate(truth, poses):
    return float(np.sqrt(np.mean(np.sum((truth[:, :2] - poses[:, :2]) ** 2, axis=1))))  # pose 0 shared


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_five_percent_false_loops_grow_the_ate_by_less_than_a_fifth(seed):
    rng = np.random.default_rng(seed)
    truth, graph, loops = _laps(rng)
    kernel = Kernel("cauchy", 3.0)
    drifted = _ate(truth, np.array(graph.poses))
    clean = _ate(truth, np.array(graph.solve(kernel).values.poses))
    assert clean < 0.2 * drifted  # the loops undo the drift
    pairs, source = false_loops(loops, truth[:, :2], rng)
    assert len(pairs) == round(0.05 * len(loops))
    for (j, i), s in zip(pairs, source, strict=True):
        a, b = loops[s]
        graph.add_loop(j, i, se2.relative(truth[a], truth[b]), np.eye(3) * 1e-4)
    bad = _ate(truth, np.array(graph.solve(kernel).values.poses))
    assert bad < 1.2 * clean
    assert _ate(truth, np.array(graph.solve(None).values.poses)) > 2 * clean  # no kernel: ruined


def test_rpe_at_10m_of_a_stretched_path_is_its_stretch():
    t = np.arange(301.0)
    line = np.column_stack([0.125 * t, np.zeros_like(t), np.zeros_like(t)])  # binary-exact steps
    ref = Trajectory.from_planar(t, line)
    stretched = Trajectory.from_planar(t, line * [1.01, 1.0, 1.0])  # 1% longer: 10 cm per 10 m
    r = mean_relative_error(ref, stretched, 10.0)
    assert r["pairs"] == 221  # i with 0.125 i + 10 <= 37.5 m
    assert r["translation_mean_m"] == pytest.approx(0.1, abs=1e-9)
    assert r["rotation_mean_rad"] == pytest.approx(0.0, abs=1e-9)
    turned = se2.compose(np.array([2.0, -1.0, 0.3]), line)  # the same path in another frame
    r = mean_relative_error(ref, Trajectory.from_planar(t, turned), 10.0)
    assert r["translation_mean_m"] == pytest.approx(0.0, abs=1e-9)
    assert mean_relative_error(ref, stretched, 40.0) is None
