"""ICP on real scans: the Stanford bunny against PCL's expected transform and against small_gicp, and 2-D
scan-to-scan matching on the Intel lab CARMEN log against its corrected poses."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from conftest import reference
from locmap.data.formats.pcd import read_pcd
from locmap.data.loaders.carmen import load_carmen
from locmap.geometry import se2
from locmap.registration import icp, scan_points

# PCL's ICP test (bun0 -> bun4, 50 iterations, correspondence distance 0.05), from the data README
PCL_EXPECTED = np.array(
    [
        [0.8806, 0.0365, -0.4724, 0.03453],
        [-0.02354, 0.9992, 0.03326, -0.001519],
        [0.4732, -0.01817, 0.8808, 0.04116],
    ]
)


@pytest.fixture(scope="module")
def bunny(data):
    folder = data / "icp" / "bunny"
    return read_pcd(folder / "bun0.pcd").xyz, read_pcd(folder / "bun4.pcd").xyz


def _angle_deg(R_a, R_b):
    return np.degrees(Rotation.from_matrix(R_a @ R_b.T).magnitude())


def test_bunny_point_to_point_reproduces_pcl(bunny):
    """Within 0.01 deg and 1 mm of PCL's transform (printed to 4 significant digits, about 0.003 deg)."""
    r = icp(*bunny, method="p2p", max_distance=0.05, max_iter=50)
    assert r.converged and r.fitness == 1.0
    assert _angle_deg(r.T[:3, :3], PCL_EXPECTED[:, :3]) < 0.01
    assert np.linalg.norm(r.T[:3, 3] - PCL_EXPECTED[:, 3]) < 1e-3


def test_bunny_gicp_agrees_with_small_gicp(bunny):
    """An independent implementation finds the same GICP minimum (6.6 deg from the point-to-point one)."""
    sg = reference("small_gicp")
    source, target = bunny
    ours = icp(
        source, target, method="gicp", max_distance=0.05, max_iter=50, tol_translation=1e-9, tol_rotation=1e-9
    )
    src, tgt = sg.PointCloud(source), sg.PointCloud(target)
    tree = sg.KdTree(tgt)
    sg.estimate_normals_covariances(tgt, tree, num_neighbors=10)
    sg.estimate_normals_covariances(src, num_neighbors=10)
    theirs = sg.align(tgt, src, tree, registration_type="GICP", max_correspondence_distance=0.05,
                      max_iterations=50, rotation_epsilon=1e-9, translation_epsilon=1e-9)  # fmt: skip
    assert _angle_deg(ours.T[:3, :3], theirs.T_target_source[:3, :3]) < 1e-4
    assert np.linalg.norm(ours.T[:3, 3] - theirs.T_target_source[:3, 3]) < 1e-6
    backend = icp(source, target, method="gicp", max_distance=0.05, max_iter=50, tol_translation=1e-9,
                  tol_rotation=1e-9, backend="small_gicp")  # fmt: skip
    assert backend.backend == "small_gicp" and _angle_deg(backend.T[:3, :3], ours.T[:3, :3]) < 1e-4
    # the covariance from small_gicp's right-perturbation Hessian, taken to the left through the adjoint,
    # and its fit from its own k-d tree: the numpy path's at the same minimum
    np.testing.assert_allclose(backend.cov, ours.cov, rtol=1e-6, atol=1e-6 * np.abs(ours.cov).max())
    assert backend.inliers == ours.inliers and backend.fitness == ours.fitness
    assert backend.inlier_rmse == pytest.approx(ours.inlier_rmse, rel=1e-9)


def test_intel_scan_to_scan_follows_the_corrected_poses(data):
    """30 consecutive scan pairs (0.76 m and 22 deg apart on average) from the corrected motion disturbed by
    (5 cm, -4 cm, 3 deg): the ICP motion is within a median 4 cm and 0.5 deg of the corrected one (itself a
    scan-matching SLAM estimate, not truth), p90 10 cm and 1.5 deg, and closer than the start."""
    scans = load_carmen(data / "carmen" / "intel-corrected.log.gz").streams["scans"]
    pose, ranges, off = scans["pose"], scans["ranges"], scans.offsets

    def points(k):
        return scan_points(ranges[off[k] : off[k + 1]], scans["angle_min"][k], scans["angle_increment"][k],
                           max_range=50.0)  # fmt: skip

    start = np.array([0.05, -0.04, np.radians(3.0)])
    errors = []
    for k in range(101, 131):
        rel = se2.relative(pose[k - 1], pose[k])
        init = se2.to_matrix(se2.compose(rel, start))
        r = icp(
            points(k),
            points(k - 1),
            init,
            method="p2plane",
            k=5,
            max_distance=0.5,
            loss="cauchy",
            max_iter=100,
        )
        e = se2.relative(rel, se2.from_matrix(r.T))
        errors.append([np.hypot(e[0], e[1]), abs(e[2])])
    errors = np.array(errors)
    median, p90 = np.median(errors, axis=0), np.percentile(errors, 90, axis=0)
    assert median[0] < 0.04 and median[1] < np.radians(0.5)
    assert p90[0] < 0.10 and p90[1] < np.radians(1.5)
    assert median[0] < 0.5 * np.hypot(*start[:2]) and median[1] < 0.2 * start[2]


def test_bunny_gicp_minimum_is_the_fit_of_the_overlap(bunny):
    """Why GICP ends 6.6 deg from PCL's answer: bun4 sees only part of bun0, and the 5 cm gate (a third of the
    bunny) pairs bun0's unseen part with the nearest wrong surface, which pulls point-to-point. Dropping the
    worst 30 % of pairs (trimmed ICP) moves point-to-point itself to within 1 deg of the GICP minimum;
    plane-to-plane pairs slide along the surfaces and do not pull there."""
    pcl_like = icp(*bunny, method="p2p", max_distance=0.05)
    gicp = icp(*bunny, method="gicp", max_distance=0.05)
    trimmed = icp(*bunny, method="p2p", max_distance=0.05, trim=0.7, max_iter=300)
    assert _angle_deg(gicp.T[:3, :3], PCL_EXPECTED[:, :3]) > 6.0
    assert _angle_deg(trimmed.T[:3, :3], gicp.T[:3, :3]) < 1.0
    assert _angle_deg(trimmed.T[:3, :3], pcl_like.T[:3, :3]) > 6.0
