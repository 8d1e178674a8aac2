"""3-D point landmarks in g2o (VERTEX_TRACKXYZ, EDGE_SE3_TRACKXYZ): exact round trip, GTSAM's readG2o reads
what we write, and a synthetic pose-and-point graph optimizes to GTSAM's optimum."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import reference
from locmap.data.formats.posegraph import PoseGraph, read_graph, write_graph
from locmap.errors import FormatError
from locmap.geometry import se3
from locmap.pipelines.graph_problem import solve_graph
from locmap.pipelines.graph_slam import PIPELINE


def _spd(rng, n, scale):
    A = rng.normal(0, 1, (n, n))
    return scale * (A @ A.T / n + np.eye(n))


def _synthetic(rng):
    """6 poses on a helix-like path and 5 landmarks; noisy odometry, a loop edge 0-5 and sightings of every
    landmark from every pose, with random SPD information matrices."""
    steps = np.column_stack([np.full(5, 1.0), rng.normal(0, 0.2, (5, 2)), rng.normal(0, 0.2, (5, 3))])
    T = [np.eye(4)]
    for xi in steps:
        T.append(T[-1] @ se3.exp(xi))
    T = np.array(T)
    marks = rng.uniform(-2, 6, (5, 3))
    edges = np.array([[k, k + 1] for k in range(5)] + [[0, 5]])
    Z = np.linalg.inv(T[edges[:, 0]]) @ T[edges[:, 1]] @ se3.exp(rng.normal(0, 0.02, (len(edges), 6)))
    xyz, q = se3.to_xyz_quat(Z)
    sightings = np.array([[i, j] for i in range(6) for j in range(5)])
    Ti = T[sightings[:, 0]]
    z = np.einsum("nji,nj->ni", Ti[:, :3, :3], marks[sightings[:, 1]] - Ti[:, :3, 3])
    z += rng.normal(0, 0.03, z.shape)
    start_xyz, start_q = se3.to_xyz_quat(T @ se3.exp(rng.normal(0, 0.05, (6, 6))))
    return PoseGraph(
        3,
        np.arange(6),
        np.column_stack([start_xyz, start_q]),
        edges,
        np.column_stack([xyz, q]),
        np.array([_spd(rng, 6, 400.0) for _ in edges]),
        landmark_ids=np.arange(10, 15),
        landmarks=marks + rng.normal(0, 0.1, marks.shape),
        landmark_edge_ids=np.column_stack([sightings[:, 0], sightings[:, 1] + 10]),
        landmark_measurements=z,
        landmark_information=np.array([_spd(rng, 3, 100.0) for _ in sightings]),
        landmark_kind="xyz",
    )


def test_round_trip_is_exact_and_gtsam_reads_it(tmp_path):
    gtsam = reference("gtsam")
    g = _synthetic(np.random.default_rng(3))
    path = tmp_path / "points.g2o"
    write_graph(path, g)
    back = read_graph(path)
    assert back.dim == 3 and back.landmark_kind == "xyz"
    for name in ("ids", "poses", "edge_ids", "landmark_ids", "landmarks", "landmark_edge_ids"):
        np.testing.assert_array_equal(getattr(back, name), getattr(g, name), err_msg=name)
    for name in ("measurements", "information", "landmark_measurements", "landmark_information"):
        np.testing.assert_array_equal(getattr(back, name), getattr(g, name), err_msg=name)
    graph, initial = gtsam.readG2o(str(path), True)
    assert graph.size() == len(g.edge_ids) + len(g.landmark_edge_ids)
    for j, xyz in zip(g.landmark_ids.tolist(), g.landmarks, strict=True):
        np.testing.assert_array_equal(initial.atPoint3(gtsam.symbol("l", j)), xyz)


def test_sensor_offsets_other_than_identity_are_refused(tmp_path):
    text = (
        "VERTEX_SE3:QUAT 0 0 0 0 0 0 0 1\nVERTEX_TRACKXYZ 1 1 2 3\nPARAMS_SE3OFFSET 0 0.5 0 0 0 0 0 1\n"
        "EDGE_SE3_TRACKXYZ 0 1 0 1 2 3 1 0 0 1 0 1\n"
    )
    (tmp_path / "offset.g2o").write_text(text)
    with pytest.raises(FormatError, match=r"offset\.g2o:4: PARAMS_SE3OFFSET 0 is not the identity"):
        read_graph(tmp_path / "offset.g2o")


def _point_factor(gtsam, pose_key, point_key, z, information):
    """GTSAM's error of a point seen in a pose's frame, Pose3.transformTo(l) - z, with its own Jacobians."""

    def error(this, values, H):
        Hp, Hl = np.zeros((3, 6), order="F"), np.zeros((3, 3), order="F")
        q = values.atPose3(this.keys()[0]).transformTo(values.atPoint3(this.keys()[1]), Hp, Hl)
        if H is not None:
            H[0], H[1] = Hp, Hl
        return q - z

    noise = gtsam.noiseModel.Gaussian.Information(information)
    return gtsam.CustomFactor(noise, [pose_key, point_key], error)


def test_pose_and_point_graph_optimizes_to_gtsams_optimum(tmp_path):
    gtsam = reference("gtsam")
    g = _synthetic(np.random.default_rng(5))
    path = tmp_path / "points.g2o"
    write_graph(path, g)
    problem, sol, _ = solve_graph(read_graph(path), PIPELINE.resolve({"init": "file"}))
    assert sol.converged

    read, initial = gtsam.readG2o(str(path), True)
    # GTSAM's reading of the pose edges; GTSAM's own point-in-pose error replaces its bearing-range factors
    factors = [read.at(k) for k in range(read.size()) if isinstance(read.at(k), gtsam.BetweenFactorPose3)]
    for (i, j), z, info in zip(
        g.landmark_edge_ids, g.landmark_measurements, g.landmark_information, strict=True
    ):
        factors.append(_point_factor(gtsam, int(i), gtsam.symbol("l", int(j)), z, info))
    graph, anchored = gtsam.NonlinearFactorGraph(), gtsam.NonlinearFactorGraph()
    for f in factors:
        graph.add(f)
        anchored.add(f)
    anchored.add(gtsam.PriorFactorPose3(0, initial.atPose3(0), gtsam.noiseModel.Isotropic.Sigma(6, 1e-8)))
    theirs = gtsam.LevenbergMarquardtOptimizer(anchored, initial, gtsam.LevenbergMarquardtParams()).optimize()

    ours = gtsam.Values()
    for k, T in zip(problem.pose_ids.tolist(), sol.values.poses, strict=True):
        ours.insert(k, gtsam.Pose3(gtsam.Rot3(T[:3, :3]), T[:3, 3]))
    for j, xyz in zip(problem.landmark_ids.tolist(), sol.values.points, strict=True):
        ours.insert(gtsam.symbol("l", j), xyz)
    assert graph.error(ours) <= 1.0001 * graph.error(theirs)
    for j, xyz in zip(problem.landmark_ids.tolist(), sol.values.points, strict=True):
        np.testing.assert_allclose(xyz, theirs.atPoint3(gtsam.symbol("l", j)), atol=1e-4)
    for k, T in zip(problem.pose_ids.tolist(), sol.values.poses, strict=True):
        np.testing.assert_allclose(T[:3, 3], theirs.atPose3(k).translation(), atol=1e-4)
    # our chi-square is twice GTSAM's error (the same residuals to second order: t_D against SE(3)'s Log)
    assert sol.cost == pytest.approx(2 * graph.error(ours), rel=1e-3)
