"""Graph SLAM on GTSAM's Victoria Park graph (load2D): GTSAM's error of our solution is no higher than its
own Levenberg-Marquardt optimum, and GTSAM's LM cannot lower it by 0.1% from there."""

from __future__ import annotations

import time

import pytest

from conftest import reference
from locmap.data.datasets import load_graph
from locmap.pipelines.graph_problem import solve_graph
from locmap.pipelines.graph_slam import PIPELINE

# GTSAM's LevenbergMarquardtOptimizer (default parameters, the first pose held by a 1e-6 prior) from the
# file's guess ends at this error on gtsam_victoria_park.txt (GTSAM 4.3, 64 iterations); it takes 6-25 s, too
# long for CI, so evidence/graph_slam.py measures it in the same run as ours
GTSAM_LM_OPTIMUM = 105330.15


def test_victoria_park_reaches_gtsam_optimum_or_lower(data):
    gtsam = reference("gtsam")
    path = data / "victoria_park" / "gtsam_victoria_park.txt"
    start = time.perf_counter()
    problem, sol, _ = solve_graph(load_graph(path), PIPELINE.resolve({}))
    assert time.perf_counter() - start < 10.0
    assert sol.converged
    graph, _ = gtsam.load2D(str(path))
    ours = gtsam.Values()
    for k, p in zip(problem.pose_ids.tolist(), sol.values.poses, strict=True):
        ours.insert(k, gtsam.Pose2(*p))
    for k, p in zip(problem.landmark_ids.tolist(), sol.values.points, strict=True):
        ours.insert(gtsam.symbol("l", k), gtsam.Point2(*p))
    error = graph.error(ours)
    assert error <= 1.001 * GTSAM_LM_OPTIMUM
    # the Cauchy warm start ends in a far lower basin than GTSAM's LM (2339 against 105330)
    assert error < 0.05 * GTSAM_LM_OPTIMUM
    # our chi-square is twice GTSAM's error at the optimum (Pose2 Logmap odometry, Rot2 bearing residuals)
    assert sol.cost == pytest.approx(2 * error, rel=1e-3)
    # a local optimum of GTSAM's own error: its LM from our solution finds no 0.1% lower
    key = int(problem.pose_ids[problem.fixed[0]])
    anchored = graph.clone()
    anchored.add(gtsam.PriorFactorPose2(key, ours.atPose2(key), gtsam.noiseModel.Isotropic.Sigma(3, 1e-6)))
    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(5)
    polished = gtsam.LevenbergMarquardtOptimizer(anchored, ours, params).optimize()
    assert graph.error(polished) >= 0.999 * error
