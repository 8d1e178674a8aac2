"""APE and RPE on real trajectories equal evo's Python API to 1e-6 (KITTI 00 with ORB-SLAM2, TUM fr1/xyz with
RGBD-SLAM).

KITTI files print rotations to about 7 digits (the ORB-SLAM2 file in float32): evo uses those matrices as they
are, locmap the nearest rotations. That moves a relative error by up to about 4e-7 times the pair's
displacement, so on KITTI the per-pair RPE errors are compared to 1e-6 (1 + displacement [m]); the statistics
agree to 1e-6 everywhere."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from conftest import reference
from locmap.data.formats.kitti import read_kitti
from locmap.data.formats.tum import read_tum
from locmap.evaluation.metrics import ape, evaluate, rpe

TOL = 1e-6


@pytest.fixture(scope="module")
def pairs(data):
    evo_files = reference("evo.tools.file_interface")
    sync = reference("evo.core.sync")
    d = data / "trajectories"
    kitti = [d / "KITTI_00_gt.txt", d / "KITTI_00_ORB.txt"]
    tum = [d / "freiburg1_xyz-groundtruth.txt", d / "freiburg1_xyz-rgbdslam.txt"]
    evo_tum = sync.associate_trajectories(
        *(evo_files.read_tum_trajectory_file(str(p)) for p in tum), max_diff=0.01
    )
    return {
        "kitti": ([read_kitti(p) for p in kitti], [evo_files.read_kitti_poses_file(str(p)) for p in kitti]),
        "tum": ([read_tum(p) for p in tum], list(evo_tum)),
    }


def evo_aligned(ref, est, method):
    est = copy.deepcopy(est)
    if method != "none":
        est.align(ref, correct_scale=method == "sim3")
    return est


def evo_stats(metric, ref, est):
    metric.process_data((ref, est))
    stats = metric.get_all_statistics()
    return {k: stats[k] for k in ("rmse", "mean", "median", "std", "min", "max")}, metric.error


def assert_stats_equal(ours, theirs):
    assert ours.keys() == theirs.keys()
    for k in ours:
        assert ours[k] == pytest.approx(theirs[k], rel=0, abs=TOL), k


@pytest.mark.parametrize("dataset", ["kitti", "tum"])
@pytest.mark.parametrize("method", ["none", "se3", "sim3"])
def test_ape_equals_evo(pairs, dataset, method):
    metrics = reference("evo.core.metrics")
    (ref, est), (eref, eest) = pairs[dataset]
    ours = ape(ref, est, align=method)
    theirs, errors = evo_stats(
        metrics.APE(metrics.PoseRelation.translation_part), eref, evo_aligned(eref, eest, method)
    )
    assert_stats_equal(ours.stats, theirs)
    assert np.allclose(ours.errors, errors, rtol=0, atol=TOL) and ours.alignment.method == method


@pytest.mark.parametrize("dataset", ["kitti", "tum"])
@pytest.mark.parametrize(
    "delta, unit, method, all_pairs",
    [
        (1, "frames", "none", False),
        (10, "frames", "sim3", True),
        (1.0, "m", "none", False),
        (2.0, "m", "se3", True),
    ],
)
def test_rpe_equals_evo(pairs, dataset, delta, unit, method, all_pairs):
    metrics = reference("evo.core.metrics")
    (ref, est), (eref, eest) = pairs[dataset]
    if dataset == "tum":
        delta = delta if unit == "frames" else delta / 10  # fr1/xyz travels about 7 m
    ours = rpe(ref, est, delta, unit, align=method, all_pairs=all_pairs)
    evo_unit = metrics.Unit.frames if unit == "frames" else metrics.Unit.meters
    metric = metrics.RPE(metrics.PoseRelation.translation_part, delta, evo_unit, all_pairs=all_pairs)
    theirs, errors = evo_stats(metric, eref, evo_aligned(eref, eest, method))
    assert len(ours.errors) == len(errors) > 50
    assert_stats_equal(ours.stats, theirs)
    tol = TOL
    if dataset == "kitti":  # see the module docstring; a pair in metres spans delta plus at most a step
        j = np.asarray(metric.delta_ids)
        tol = TOL * (1.0 + (est.distances[j] - est.distances[j - delta] if unit == "frames" else delta + 2.0))
    assert np.all(np.abs(ours.errors - errors) <= tol)


def test_evaluate_reads_files_and_matches(data, pairs):
    d = data / "trajectories"
    (ref, est), _ = pairs["tum"]
    stats, _ = evaluate(
        "ape", d / "freiburg1_xyz-groundtruth.txt", d / "freiburg1_xyz-rgbdslam.txt", align="se3"
    )
    direct = ape(ref, est, "se3")
    assert {k: stats[k] for k in direct.stats} == direct.stats and stats["matched"] == len(direct.errors)
    assert stats["sse"] == pytest.approx(np.sum(direct.errors**2)) and stats["unit"] == "m"
    (ref, est), _ = pairs["kitti"]
    stats, _ = evaluate("rpe", d / "KITTI_00_gt.txt", d / "KITTI_00_ORB.txt", "auto", "sim3", 5.0, "m")
    direct = rpe(ref, est, 5.0, "m", "sim3")
    assert {k: stats[k] for k in direct.stats} == direct.stats and stats["pairs"] == len(direct.errors)


EVO_RELATIONS = {
    "rot_part": "rotation_part",
    "angle_deg": "rotation_angle_deg",
    "angle_rad": "rotation_angle_rad",
    "full": "full_transformation",
}


@pytest.mark.parametrize("relation", sorted(EVO_RELATIONS))
def test_pose_relations_equal_evo(pairs, relation):
    """evo's -r: APE and RPE (1 frame) of the rotation part, angle and full transform on TUM fr1/xyz."""
    metrics = reference("evo.core.metrics")
    (ref, est), (eref, eest) = pairs["tum"]
    pr = getattr(metrics.PoseRelation, EVO_RELATIONS[relation])
    theirs, errors = evo_stats(metrics.APE(pr), eref, evo_aligned(eref, eest, "se3"))
    ours = ape(ref, est, "se3", relation=relation)
    assert_stats_equal(ours.stats, theirs)
    assert np.allclose(ours.errors, errors, rtol=0, atol=TOL)
    theirs, errors = evo_stats(metrics.RPE(pr, 1, metrics.Unit.frames), eref, eest)
    assert_stats_equal(rpe(ref, est, 1, "frames", relation=relation).stats, theirs)


def test_scale_only_alignment_equals_evo(pairs):
    """evo's -s without -a corrects the scale alone."""
    metrics = reference("evo.core.metrics")
    (ref, est), (eref, eest) = pairs["kitti"]
    eest = copy.deepcopy(eest)
    eest.align(eref, correct_scale=True, correct_only_scale=True)
    theirs, _ = evo_stats(metrics.APE(metrics.PoseRelation.translation_part), eref, eest)
    assert_stats_equal(ape(ref, est, "scale").stats, theirs)
