"""The graph-slam pipeline through the runner: optimized.g2o read back by GTSAM, metrics, layout."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import reference
from locmap.data.formats.posegraph import read_graph
from locmap.pipelines import runner
from locmap.pipelines.graph_slam import PIPELINE, graph_recording


def test_graph_slam_writes_optimized_g2o_that_gtsam_reads(data, tmp_path):
    gtsam = reference("gtsam")
    path = data / "posegraph" / "intel.g2o"
    out = tmp_path / "run"
    metrics = runner.run(PIPELINE, graph_recording(path), {}, out, dataset="intel-graph", report=False)
    written = json.loads((out / "metrics.json").read_text())
    assert written["solver"]["final_cost"] == pytest.approx(metrics["solver"]["final_cost"])
    assert metrics["solver"]["final_cost"] < metrics["solver"]["initial_cost"]
    assert metrics["solver"]["iterations"] >= 1 and metrics["solve_s"] > 0
    original, optimized = read_graph(path), read_graph(out / "optimized.g2o")
    np.testing.assert_array_equal(optimized.ids, np.sort(original.ids))
    np.testing.assert_array_equal(optimized.edge_ids, original.edge_ids)
    np.testing.assert_array_equal(optimized.measurements, original.measurements)
    graph, values = gtsam.readG2o(str(out / "optimized.g2o"), False)
    assert 2 * graph.error(values) == pytest.approx(metrics["solver"]["final_cost"], rel=1e-3)
    est = np.load(out / "estimate.npz")
    np.testing.assert_array_equal(est["t"], np.arange(len(original.ids), dtype=float))


def test_graph_slam_rejects_a_recording():
    from locmap.data.recording import Recording
    from locmap.errors import SettingsError

    with pytest.raises(SettingsError, match="pose-graph"):
        PIPELINE.run(Recording("r", {}), PIPELINE.resolve({}), np.random.default_rng(0), None)


def test_graph_slam_writes_landmark_marginals_that_match_gtsam(data, tmp_path):
    gtsam = reference("gtsam")
    path = data / "posegraph" / "gtsam_example.graph"
    out = tmp_path / "run"
    metrics = runner.run(PIPELINE, graph_recording(path), {}, out, dataset="example", report=False)
    assert metrics["marginals_s"] > 0
    rows = np.loadtxt(out / "landmarks.csv", delimiter=",", skiprows=1, ndmin=2)
    opt = read_graph(out / "optimized.g2o")
    np.testing.assert_array_equal(rows[:, 0], opt.landmark_ids)
    # GTSAM's load2D keys poses by id and landmarks as l<id>: its marginals at our optimum
    graph, _ = gtsam.load2D(str(path))
    ours = gtsam.Values()
    for k, p in zip(opt.ids.tolist(), opt.poses, strict=True):
        ours.insert(k, gtsam.Pose2(*p))
    for k, p in zip(opt.landmark_ids.tolist(), opt.landmarks, strict=True):
        ours.insert(gtsam.symbol("l", k), gtsam.Point2(*p))
    first = int(opt.ids[0])
    graph.add(
        gtsam.PriorFactorPose2(first, ours.atPose2(first), gtsam.noiseModel.Diagonal.Sigmas([1e-6] * 3))
    )
    theirs = gtsam.Marginals(graph, ours)
    for row in rows:
        c = theirs.marginalCovariance(gtsam.symbol("l", int(row[0])))
        # 0.2% apart: GTSAM's Pose2 error is Logmap(Z^-1 T_i^-1 T_j), ours its [x, y, theta], whose Jacobians
        # differ where residuals are not small
        np.testing.assert_allclose(
            row[3:], [c[0, 0], c[0, 1], c[1, 1]], rtol=1e-2, atol=1e-3 * np.abs(c).max()
        )
