"""Graph SLAM solver against GTSAM: GTSAM's error of our optimum within 0.1% of its own optimum, or lower."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import reference
from locmap.data.datasets import load_graph
from locmap.pipelines.graph_problem import problem_from_graph, solve_graph
from locmap.pipelines.graph_slam import PIPELINE
from locmap.slam.graph import factors as fx
from locmap.slam.graph.kernels import Kernel
from locmap.slam.graph.solver import marginals, optimize, total_cost


def _gtsam_2d(gtsam, path, poses, pose_ids):
    graph, _ = gtsam.readG2o(str(path), False)
    values = gtsam.Values()
    for k, p in zip(pose_ids.tolist(), poses, strict=True):
        values.insert(k, gtsam.Pose2(*p))
    return graph, values


def _gtsam_optimum(gtsam, graph, initial):
    graph = graph.clone()
    key = int(initial.keys()[0])
    graph.add(gtsam.PriorFactorPose2(key, initial.atPose2(key), gtsam.noiseModel.Diagonal.Sigmas([1e-6] * 3)))
    return graph.error(
        gtsam.LevenbergMarquardtOptimizer(graph, initial, gtsam.LevenbergMarquardtParams()).optimize()
    )


@pytest.mark.parametrize("name", ["input_M3500_g2o.g2o", "intel.g2o"])
def test_2d_optimum_matches_gtsam(data, name):
    gtsam = reference("gtsam")
    path = data / "posegraph" / name
    g = load_graph(path)
    problem, sol, _ = solve_graph(g, PIPELINE.resolve({}))
    assert sol.converged
    graph, ours = _gtsam_2d(gtsam, path, sol.values.poses, problem.pose_ids)
    _, file_initial = gtsam.readG2o(str(path), False)
    theirs = _gtsam_optimum(gtsam, graph, file_initial)
    assert graph.error(ours) <= 1.001 * theirs
    # our chi-square is twice GTSAM's error for these (x, y, theta) residuals at the optimum
    assert sol.cost == pytest.approx(2 * graph.error(ours), rel=1e-3)


@pytest.mark.parametrize("name", ["sphere2500.g2o", "parking-garage.g2o"])
def test_3d_optimum_matches_gtsam(data, name):
    gtsam = reference("gtsam")
    path = data / "posegraph" / name
    problem, sol, _ = solve_graph(load_graph(path), PIPELINE.resolve({}))
    assert sol.converged and sol.iterations <= 10
    graph, initial = gtsam.readG2o(str(path), True)
    ours = gtsam.Values()
    for k, T in zip(problem.pose_ids.tolist(), sol.values.poses, strict=True):
        ours.insert(k, gtsam.Pose3(gtsam.Rot3(T[:3, :3]), T[:3, 3]))
    anchored = graph.clone()
    key = int(initial.keys()[0])
    anchored.add(gtsam.PriorFactorPose3(key, initial.atPose3(key), gtsam.noiseModel.Isotropic.Sigma(6, 1e-6)))
    params = gtsam.LevenbergMarquardtParams()
    theirs = anchored.error(gtsam.LevenbergMarquardtOptimizer(anchored, initial, params).optimize())
    assert graph.error(ours) <= 1.001 * theirs
    # our cost is twice GTSAM's error: the same residuals to second order (t_D against SE(3)'s Log)
    assert sol.cost == pytest.approx(2 * graph.error(ours), rel=1e-3)


def test_edges_only_manhattan_converges(data):
    gtsam = reference("gtsam")
    path = data / "posegraph" / "manhattan.g2o"
    g = load_graph(path)
    assert not g.has_initial_guess
    problem, sol, _ = solve_graph(g, PIPELINE.resolve({}))
    assert sol.converged and sol.iterations < 30
    graph, ours = _gtsam_2d(gtsam, path, sol.values.poses, problem.pose_ids)
    # GTSAM from odometry composed along the tree reaches no lower optimum in its own error. Manhattan keeps
    # large residuals, where GTSAM's Pose2 Logmap error and g2o's [x, y, theta] error differ: compare optima
    tree = problem_from_graph(g, "tree")
    _, tree_values = _gtsam_2d(gtsam, path, tree.values.poses, problem.pose_ids)
    assert sol.cost <= 1.001 * 2 * _gtsam_optimum(gtsam, graph, tree_values)
    assert graph.error(ours) < 0.01 * graph.error(tree_values)


def test_gauss_newton_reaches_the_lm_optimum_and_kernels_resist_an_outlier(data):
    g = load_graph(data / "posegraph" / "intel.g2o")
    problem = problem_from_graph(g)
    lm = optimize(problem.factors, problem.values, fixed=problem.fixed)
    gn = optimize(problem.factors, problem.values, fixed=problem.fixed, method="gn")
    assert gn.cost == pytest.approx(lm.cost, rel=1e-6)
    # a false loop closure between the first and the middle pose, 50 m off, added at the clean optimum
    b = problem.factors[0]
    n = len(problem.pose_ids)
    bad = fx.Between2D(
        np.vstack([b.keys, [[0, n // 2]]]),
        np.vstack([b.measurement, [[50.0, 0.0, 1.0]]]),
        np.concatenate([b.information, b.information[:1]]),
    )
    clean = lm.values.poses
    errors = {}
    for kernel in (None, Kernel("huber", 1.0), Kernel("cauchy", 1.0)):
        sol = optimize([bad], lm.values, fixed=problem.fixed, kernel=kernel)
        errors[kernel and kernel.name] = np.max(
            np.linalg.norm(sol.values.poses[:, :2] - clean[:, :2], axis=1)
        )
        assert sol.cost == pytest.approx(total_cost([bad], sol.values, kernel))
    # the outlier bends the least-squares map by tens of metres; Huber bounds its pull, Cauchy rejects it
    assert errors[None] > 20.0
    assert errors["huber"] < 0.9 * errors[None]
    assert errors["cauchy"] < 0.05 * errors[None]


def test_marginals_match_gtsam_on_intel(data):
    gtsam = reference("gtsam")
    path = data / "posegraph" / "intel.g2o"
    problem, sol, _ = solve_graph(load_graph(path), PIPELINE.resolve({}))
    chosen = [0, 100, 700, len(problem.pose_ids) - 1]
    ours = marginals(problem.factors, sol.values, poses=chosen, fixed=problem.fixed)
    np.testing.assert_array_equal(ours.poses[0], 0.0)
    graph, values = _gtsam_2d(gtsam, path, sol.values.poses, problem.pose_ids)
    key = int(problem.pose_ids[problem.fixed[0]])
    graph.add(gtsam.PriorFactorPose2(key, values.atPose2(key), gtsam.noiseModel.Diagonal.Sigmas([1e-6] * 3)))
    theirs = gtsam.Marginals(graph, values)
    for row, v in enumerate(chosen[1:], start=1):
        # GTSAM's Pose2 tangent is the body frame: rotate its [x, y] block into the world frame
        c, s = np.cos(sol.values.poses[v, 2]), np.sin(sol.values.poses[v, 2])
        A = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        expected = A @ theirs.marginalCovariance(int(problem.pose_ids[v])) @ A.T
        np.testing.assert_allclose(ours.poses[row], expected, rtol=1e-3, atol=1e-6 * np.abs(expected).max())
