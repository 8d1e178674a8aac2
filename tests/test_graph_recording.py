"""graph-slam on recordings: the odometry factor's covariance against Monte Carlo, windowed solves against
the batch optimum, MR.CLAM 7 excerpts against Vicon and the surveyed map (batch and online), and a Victoria
Park excerpt (EKF-SLAM's association as the front end) against the GPS and EKF-SLAM."""

from __future__ import annotations

import json

import numpy as np
import pytest

from locmap.data.datasets import load_recording
from locmap.data.formats.posegraph import read_graph
from locmap.errors import SettingsError
from locmap.evaluation.align import se2_alignment
from locmap.evaluation.metrics import evaluate
from locmap.models.motion import Unicycle
from locmap.pipelines import runner
from locmap.pipelines.dead_reckoning import PIPELINE as DEAD_RECKONING
from locmap.pipelines.ekf_slam import PIPELINE as EKF_SLAM
from locmap.pipelines.graph_slam import PIPELINE
from locmap.pipelines.graph_slam_recording import rear_axle_reading
from locmap.slam.graph.incremental import GraphBuilder, solve_all, solve_window


def test_between_factor_matches_monte_carlo_and_closed_form():
    model = Unicycle()
    rng = np.random.default_rng(3)
    u = np.tile([0.05, 0.02], (40, 1))
    U = np.diag([1e-4, 4e-4])
    b = GraphBuilder()
    b.keyframe(0.0)
    for k in range(len(u)):
        b.move(model, u[k], U)
    b.keyframe(1.0)
    between = b.factors()[0]
    z = between.measurement[0]
    # a constant-curvature arc: 2 m along, 0.8 rad of turning
    radius = 2.0 / 0.8
    np.testing.assert_allclose(z, [radius * np.sin(0.8), radius * (1 - np.cos(0.8)), 0.8], atol=1e-9)
    # the factor's covariance against 4000 noisy runs, both of the Log error e = [R_z^T (t - t_z), dtheta]
    x = np.zeros((4000, 3))
    for k in range(len(u)):
        x = model.f(x, u[k] + rng.multivariate_normal(np.zeros(2), U, size=len(x)))
    c, s = np.cos(z[2]), np.sin(z[2])
    d = x - z
    e = np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], d[:, 2]])
    cov = np.linalg.inv(between.information[0])
    sample = np.cov(e.T)
    # sampling error of a covariance from 4000 draws: about 2 / sqrt(4000) = 3% of each variance
    np.testing.assert_allclose(np.diag(sample), np.diag(cov), rtol=0.1)
    corr = sample[0, 1] / np.sqrt(sample[0, 0] * sample[1, 1])
    assert corr == pytest.approx(cov[0, 1] / np.sqrt(cov[0, 0] * cov[1, 1]), abs=0.05)


@pytest.fixture(scope="module")
def excerpt(data):
    rec = load_recording(data / "mrclam" / "MRCLAM_Dataset7", robot=1)
    t0 = rec.span[0] + 100.0
    return rec.between(t0, t0 + 300.0)


@pytest.fixture(scope="module")
def dead_reckoning_ate(excerpt, tmp_path_factory):
    """The aligned ATE [m] of dead reckoning on the same commands (the graph's initial guess)."""
    out = tmp_path_factory.mktemp("dr") / "run"
    runner.run(DEAD_RECKONING, excerpt, {}, out, dataset="mrclam7", report=False)
    return evaluate("ape", out / "groundtruth.tum", out / "estimate.tum", align="se2")[0]["rmse"]


def test_a_window_over_the_whole_graph_is_the_batch_solve(excerpt):
    excerpt = excerpt.between(excerpt.span[0], excerpt.span[0] + 100.0)
    from locmap.pipelines.defaults import SLAM_BY_STREAM
    from locmap.pipelines.ekf_slam import Motion
    from locmap.pipelines.graph_slam_recording import _epochs

    motion = Motion(excerpt, SLAM_BY_STREAM["landmarks"])
    R = np.diag([0.15**2, 0.05**2])
    builders = [GraphBuilder(), GraphBuilder()]
    for t, kind, item in _epochs(excerpt, motion.stream):
        for b in builders:
            if kind == "move":
                b.move(motion.model, *motion.step(item))
            else:
                b.keyframe(t)
                b.observe(*item, R)
    whole = solve_all(builders[0], method="lm", rel_tol=1e-9, max_iterations=200)
    window = solve_window(builders[1], len(builders[1].poses), method="lm", rel_tol=1e-9, max_iterations=200)
    assert whole.converged and window.converged
    assert window.cost == pytest.approx(whole.cost, rel=1e-6)
    np.testing.assert_allclose(builders[1].values().points, builders[0].values().points, atol=1e-4)
    # a short window holds the older poses: it changes only the newest keyframes
    before = np.array(builders[1].poses)
    builders[1].poses[-1] = builders[1].poses[-1] + [0.3, 0.0, 0.0]
    solve_window(builders[1], 5, method="gn-lm")
    after = np.array(builders[1].poses)
    np.testing.assert_array_equal(after[:-5], before[:-5])
    np.testing.assert_allclose(after[-1], before[-1], atol=0.05)


@pytest.mark.parametrize("mode", ["batch", "online"])
def test_graph_slam_on_a_mrclam7_excerpt(excerpt, dead_reckoning_ate, tmp_path, mode):
    out = tmp_path / mode
    metrics = runner.run(PIPELINE, excerpt, {"mode": mode}, out, dataset="mrclam7", report=False)
    written = json.loads((out / "metrics.json").read_text())
    assert written["landmark_rmse_m"] == pytest.approx(metrics["landmark_rmse_m"])
    assert metrics["solver"]["converged"]
    # five minutes of dead reckoning drift by 0.8 m (aligned); the graph's landmarks pull it back
    assert dead_reckoning_ate > 0.6
    assert metrics["ate_rmse_m"] < 0.5 * dead_reckoning_ate
    assert metrics["landmark_rmse_m"] < 0.3 and metrics["landmarks_scored"] == 15
    rows = np.loadtxt(out / "landmarks.csv", delimiter=",", skiprows=1, ndmin=2)
    assert len(rows) == 15 and np.all(rows[:, 3] > 0) and np.all(rows[:, 5] > 0)
    graph = read_graph(out / "optimized.g2o")
    assert len(graph.ids) == metrics["counters"]["keyframes"]
    assert len(graph.landmark_edge_ids) == metrics["counters"]["sightings"]
    if mode == "online":
        assert metrics["online_realtime_factor"] > 1.0
        assert metrics["counters"]["window_solves"] > 200


def test_graph_slam_map_of_mrclam1_against_the_survey(data, tmp_path):
    rec = load_recording(data / "mrclam" / "MRCLAM_Dataset1", robot=1)
    t0 = rec.span[0] + 100.0
    metrics = runner.run(
        PIPELINE, rec.between(t0, t0 + 300.0), {}, tmp_path / "run", dataset="mrclam1", report=False
    )
    assert metrics["solver"]["converged"] and metrics["landmarks_scored"] == 15
    rows = np.loadtxt(tmp_path / "run" / "landmarks.csv", delimiter=",", skiprows=1, ndmin=2)
    ids, xy = rows[:, 0].astype(np.int64), rows[:, 1:3]
    truth = {int(i): p[:2] for i, p in zip(rec.landmarks.ids, rec.landmarks.xy, strict=True)}
    # Dataset1's landmarks 11 and 17 sit at each other's surveyed positions (EKF-SLAM maps them the same
    # way): align on the other 13, then score 11 and 17 against whichever of the two surveyed places fits
    others = ~np.isin(ids, [11, 17])
    lift = np.column_stack
    src = lift([xy[others], np.zeros(int(others.sum()))])
    R3, t3 = se2_alignment(src, lift([np.array([truth[i] for i in ids[others]]), np.zeros(len(src))]))
    placed = dict(zip(ids.tolist(), xy @ R3[:2, :2].T + t3[:2], strict=True))
    err = {i: np.hypot(*(placed[i] - truth[i])) for i in ids.tolist()}
    assert max(err[i] for i in ids[others].tolist()) < 0.4
    assert np.sqrt(np.mean([err[i] ** 2 for i in ids[others].tolist()])) < 0.2
    swapped = [np.hypot(*(placed[11] - truth[17])), np.hypot(*(placed[17] - truth[11]))]
    assert min(err[11], swapped[0]) < 0.4 and min(err[17], swapped[1]) < 0.4


def test_rear_axle_reading_places_the_same_point_with_the_mapped_covariance():
    offset = np.array([3.78, 0.5, 0.2])
    z, R = np.array([12.0, -0.7]), np.diag([1.0, 0.05**2])

    def point(r, b, pose_offset):
        a = pose_offset[2] + b
        return pose_offset[:2] + r * np.array([np.cos(a), np.sin(a)])

    zb, Rb = rear_axle_reading(z, R, offset)
    np.testing.assert_allclose(point(*zb, np.zeros(3)), point(*z, offset), atol=1e-12)
    # J by central differences of the map [r, b] -> [range, bearing] from the robot's origin
    J = np.zeros((2, 2))
    for k, h in enumerate((1e-6, 1e-8)):
        dz = np.eye(2)[k] * h
        J[:, k] = (rear_axle_reading(z + dz, R, offset)[0] - rear_axle_reading(z - dz, R, offset)[0]) / (
            2 * h
        )
    np.testing.assert_allclose(Rb, J @ R @ J.T, rtol=1e-5)


@pytest.fixture(scope="module")
def victoria_excerpt(data):
    rec = load_recording(data / "victoria_park")
    return rec.between(rec.span[0], rec.span[0] + 120.0)


def test_graph_slam_on_a_victoria_park_excerpt_against_gps_and_ekf_slam(victoria_excerpt, tmp_path):
    ekf = runner.run(EKF_SLAM, victoria_excerpt, {}, tmp_path / "ekf", dataset="victoria-park", report=False)
    graph = runner.run(PIPELINE, victoria_excerpt, {}, tmp_path / "g", dataset="victoria-park", report=False)
    assert (
        graph["solver"]["converged"] and graph["solver"]["final_cost"] < 0.1 * graph["solver"]["initial_cost"]
    )
    # the same front end: the graph keeps EKF-SLAM's confirmed landmarks, scored on the same fixes
    assert graph["counters"]["landmarks"] == ekf["counters"]["landmarks_confirmed"] > 40
    assert graph["gnss_fixes_scored"] == ekf["gnss_fixes_scored"] > 250
    # two minutes of driving: EKF-SLAM is within about 3.6 m of the GPS; the batch solution no worse
    assert ekf["gnss_rmse_m"] < 5.0
    assert graph["gnss_rmse_m"] <= ekf["gnss_rmse_m"] + 0.1
    rows = np.loadtxt(tmp_path / "g" / "landmarks.csv", delimiter=",", skiprows=1, ndmin=2)
    assert len(rows) == graph["counters"]["landmarks"] and np.all(rows[:, 3] > 0) and np.all(rows[:, 5] > 0)
    assert len(read_graph(tmp_path / "g" / "optimized.g2o").ids) == graph["counters"]["keyframes"]


def test_graph_slam_on_detections_needs_batch_mode(victoria_excerpt, tmp_path):
    with pytest.raises(SettingsError, match="mode=batch"):
        runner.run(PIPELINE, victoria_excerpt, {"mode": "online"}, tmp_path, dataset="vp", report=False)
