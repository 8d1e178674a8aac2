"""Odometry scores (RPE at one frame, KITTI segment errors) against closed forms and evo."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import reference
from locmap.data.trajectory import Trajectory
from locmap.evaluation.scoring import frame_error, kitti_error, score
from locmap.geometry import se2


def path(steps) -> Trajectory:
    """A planar trajectory from its increments (N, 3), starting at the origin, one pose a second."""
    poses = [np.zeros(3)]
    for z in steps:
        poses.append(se2.compose(poses[-1], z))
    return Trajectory.from_planar(np.arange(len(poses), dtype=float), np.array(poses))


def test_frame_error_is_the_increment_error():
    n, eps = 50, 0.01
    ref = path(np.tile([1.0, 0.0, 0.0], (n, 1)))
    est = path(np.tile([1.1, 0.0, eps], (n, 1)))  # E = (1, 0, 0)^-1 (1.1, 0, eps) = (0.1, 0, eps)
    e = frame_error(ref, est)
    assert e["pairs"] == n
    for key, value in (("translation", 0.1), ("rotation", eps)):
        unit = "m" if key == "translation" else "rad"
        assert e[f"{key}_median_{unit}"] == pytest.approx(value, abs=1e-12)
        assert e[f"{key}_rmse_{unit}"] == pytest.approx(value, abs=1e-12)


def test_kitti_error_closed_form():
    n, scale, eps = 100, 1.02, 1e-3
    ref = path(np.tile([1.0, 0.0, 0.0], (n, 1)))  # 1 m a frame: j = i + L + 1 (the first frame beyond L)
    lengths = np.array([10.0, 20.0, 30.0, 40.0, 50.0])
    segments = n - lengths  # i = 0 .. n - L - 1
    per_length = (scale - 1.0) * (lengths + 1) / lengths
    k = kitti_error(ref, path(np.tile([scale, 0.0, 0.0], (n, 1))))
    assert k["segments"] == segments.sum()
    assert k["translation_error"] == pytest.approx(np.sum(segments * per_length) / segments.sum(), abs=1e-12)
    assert k["by_length"]["30"]["translation_error"] == pytest.approx(per_length[2], abs=1e-12)
    assert k["rotation_error_rad_per_m"] == pytest.approx(0.0, abs=1e-9)
    turn = kitti_error(ref, path(np.tile([1.0, 0.0, eps], (n, 1))))
    rotation = eps * (lengths + 1) / lengths
    assert turn["rotation_error_rad_per_m"] == pytest.approx(
        np.sum(segments * rotation) / segments.sum(), rel=1e-9
    )
    assert kitti_error(path(np.tile([1.0, 0.0, 0.0], (5, 1))), path(np.tile([1.0, 0.0, 0.0], (5, 1)))) is None


def test_frame_error_equals_evo():
    metrics, trajectory = reference("evo.core.metrics"), reference("evo.core.trajectory")
    rng = np.random.default_rng(3)
    steps = np.column_stack([rng.uniform(0.2, 1.0, 80), rng.normal(0, 0.05, 80), rng.normal(0, 0.3, 80)])
    ref = path(steps)
    est = path(steps + rng.normal(0, [0.03, 0.03, 0.01], steps.shape))
    ours = frame_error(ref, est)
    poses = [trajectory.PosePath3D(poses_se3=list(t.matrices)) for t in (ref, est)]
    for relation, key in (
        (metrics.PoseRelation.translation_part, "translation"),
        (metrics.PoseRelation.rotation_angle_rad, "rotation"),
    ):
        rpe = metrics.RPE(relation, delta=1, delta_unit=metrics.Unit.frames, all_pairs=True)
        rpe.process_data(tuple(poses))
        unit = "m" if key == "translation" else "rad"
        assert ours[f"{key}_median_{unit}"] == pytest.approx(np.median(rpe.error), abs=1e-9)
        assert ours[f"{key}_rmse_{unit}"] == pytest.approx(
            rpe.get_statistic(metrics.StatisticsType.rmse), abs=1e-9
        )


def test_score_adds_odometry_errors_for_origin_alignment_only():
    ref = path(np.tile([1.0, 0.0, 0.01], (60, 1)))
    est = path(np.tile([1.05, 0.0, 0.01], (60, 1)))
    odom = score(est, ref, "pose2", "origin").metrics
    assert odom["rpe_1_frame"]["translation_median_m"] == pytest.approx(0.05, abs=1e-9)
    assert odom["kitti"]["segments"] > 0
    assert "kitti" not in score(est, ref, "pose2", "none").metrics
