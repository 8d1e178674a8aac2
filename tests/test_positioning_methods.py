"""Positioning methods on simulated geometry: exactness on noise-free data, covariance against Monte Carlo
scatter, closed forms against Gauss-Newton, degenerate geometry raising GeometryError."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats
from scipy.spatial.transform import Rotation

from locmap.errors import GeometryError, InputError
from locmap.geometry.wgs84 import geodetic_to_ecef
from locmap.positioning.beacon_pose import align_points, beacon_pose, range_bearing
from locmap.positioning.dop import dop, dop_from_geometry
from locmap.positioning.multilateration import multilaterate
from locmap.positioning.robust import ransac_trilaterate
from locmap.positioning.triangulation import bearings_from, triangulate, triangulate_three
from locmap.positioning.trilateration import (
    circle_intersection,
    trilaterate,
    trilaterate_circles,
    trilaterate_linear,
)
from locmap.positioning.virtual import earlier_in_current, virtual_beacons, virtual_bearings

BEACONS_2D = np.array([[-20.0, -15.0], [25.0, -10.0], [5.0, 30.0], [-15.0, 20.0]])
RUNS = 400


def _mean_nees_ok(errors, covs):
    """Mean NEES over the runs inside the two-sided 99.9 % chi-square interval."""
    n, d = errors.shape
    nees = np.einsum("ni,ni->n", errors, np.linalg.solve(covs, errors[..., None])[..., 0])
    lo, hi = stats.chi2.ppf([0.0005, 0.9995], n * d) / n
    return lo <= nees.mean() <= hi, nees.mean()


def _scatter_matches(errors, cov, rtol=0.2):
    """Sample covariance of the errors against the predicted one, relative to its largest entry."""
    sample = np.cov(errors.T, bias=True)
    return np.max(np.abs(sample - cov)) <= rtol * np.max(np.abs(cov))


def test_linear_and_iterative_trilateration_agree_noise_free_2d_3d():
    rng = np.random.default_rng(1)
    for dim in (2, 3):
        for _ in range(20):
            b = rng.uniform(-50, 50, (6, dim))
            p = rng.uniform(-30, 30, dim)
            r = np.linalg.norm(p - b, axis=1)
            lin = trilaterate_linear(b, r).x
            gn = trilaterate(b, r, x0=p + rng.normal(0, 5, dim)).x
            np.testing.assert_allclose(lin, gn, atol=1e-9)
            np.testing.assert_allclose(gn, p, atol=1e-9)
            if dim == 2:
                np.testing.assert_allclose(trilaterate_circles(b, r).x, p, atol=1e-6)


@pytest.mark.parametrize("method", [trilaterate, trilaterate_linear, trilaterate_circles])
def test_trilateration_covariance_matches_scatter(method):
    rng = np.random.default_rng(2)
    p = np.array([3.0, 4.0])
    sigma = np.array([0.3, 0.5, 0.2, 0.4])
    true_r = np.linalg.norm(p - BEACONS_2D, axis=1)
    fixes = [method(BEACONS_2D, true_r + rng.normal(0, sigma), sigma) for _ in range(RUNS)]
    err = np.array([f.x for f in fixes]) - p
    covs = np.array([f.cov for f in fixes])
    if method is not trilaterate_circles:  # the clustering centroid is not the least-squares estimate
        ok, nees = _mean_nees_ok(err, covs)
        assert ok, nees
    # the circle fix's own scatter is wider than the LS covariance, but within twice it
    rtol = 0.2 if method is not trilaterate_circles else 1.0
    assert _scatter_matches(err, covs.mean(axis=0), rtol)


def test_range_model_scale_offset_undone():
    p = np.array([-4.0, 7.0])
    r = 1.05 * np.linalg.norm(p - BEACONS_2D, axis=1) + 0.3
    np.testing.assert_allclose(trilaterate(BEACONS_2D, r, scale=1.05, offset=0.3).x, p, atol=1e-9)
    np.testing.assert_allclose(trilaterate_linear(BEACONS_2D, r, scale=1.05, offset=0.3).x, p, atol=1e-9)


def test_trilateration_degenerate_geometry_raises():
    r = np.ones(3) * 5
    with pytest.raises(GeometryError, match="at least 3"):
        trilaterate(BEACONS_2D[:2], r[:2])
    with pytest.raises(GeometryError, match="collinear"):
        trilaterate([[0, 0], [1, 1], [2, 2]], r)
    with pytest.raises(GeometryError, match="coincide"):
        trilaterate_linear([[0, 0], [0, 0], [2, 5]], r)
    with pytest.raises(GeometryError, match="coplanar"):
        trilaterate([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], np.ones(4))
    with pytest.raises(InputError, match="ranges"):
        trilaterate(BEACONS_2D, [1.0, 2.0])


def test_circle_intersection_cases():
    np.testing.assert_allclose(circle_intersection([0, 0], 5, [8, 0], 5), [[4, 3], [4, -3]], atol=1e-12)
    np.testing.assert_allclose(circle_intersection([0, 0], 1, [2, 0], 1), [[1, 0]])  # outer tangent
    np.testing.assert_allclose(circle_intersection([0, 0], 3, [1, 0], 2), [[3, 0]])  # inner tangent
    with pytest.raises(GeometryError, match="apart"):
        circle_intersection([0, 0], 1, [5, 0], 1)
    with pytest.raises(GeometryError, match="inside"):
        circle_intersection([0, 0], 5, [1, 0], 1)
    with pytest.raises(GeometryError, match="concentric"):
        circle_intersection([1, 1], 2, [1, 1], 3, nearest=True)
    np.testing.assert_allclose(circle_intersection([0, 0], 1, [5, 0], 1, nearest=True), [[2.5, 0]])
    np.testing.assert_allclose(circle_intersection([0, 0], 5, [1, 0], 1, nearest=True), [[3.5, 0]])


def test_triangulation_closed_form_equals_gauss_newton_noise_free():
    rng = np.random.default_rng(3)
    done = 0
    while done < 30:
        b = rng.uniform(-20, 20, (3, 2))
        pose = np.array([*rng.uniform(-10, 10, 2), rng.uniform(-np.pi, np.pi)])
        phi = bearings_from(pose, b)
        try:
            closed = triangulate_three(b, phi)
            gn = triangulate(b, phi, x0=pose + [1.0, -1.0, 0.1]).x
        except GeometryError:
            continue
        np.testing.assert_allclose(closed, gn, atol=1e-7)
        np.testing.assert_allclose(closed, pose, atol=1e-7)
        done += 1


def test_triangulation_covariance_matches_scatter():
    rng = np.random.default_rng(4)
    pose = np.array([2.0, 1.0, 0.4])
    sigma = 0.01
    phi = bearings_from(pose, BEACONS_2D)
    fixes = [triangulate(BEACONS_2D, phi + rng.normal(0, sigma, 4), sigma) for _ in range(RUNS)]
    err = np.array([f.x for f in fixes]) - pose
    err[:, 2] = (err[:, 2] + np.pi) % (2 * np.pi) - np.pi
    ok, nees = _mean_nees_ok(err, np.array([f.cov for f in fixes]))
    assert ok, nees
    assert _scatter_matches(err, fixes[0].cov)


def test_triangulation_on_one_circle_is_refused():
    # robot and the three beacons on the unit circle: the inscribed-angle circles coincide
    ang = np.array([0.3, 1.9, 3.6])
    b = np.column_stack([np.cos(ang), np.sin(ang)]) * 10
    pose = np.array([10 * np.cos(5.0), 10 * np.sin(5.0), 0.2])
    phi = bearings_from(pose, b)
    with pytest.raises(GeometryError, match="one circle"):
        triangulate_three(b, phi)
    with pytest.raises(GeometryError, match="condition number|rank"):
        triangulate(b, phi, x0=pose + [0.5, 0.5, 0.0])
    # well inside the triangle the condition number is modest
    assert triangulate(b, bearings_from(np.array([0.5, 0.2, 0.0]), b)).condition < 100
    with pytest.raises(GeometryError, match="at least 3"):
        triangulate(b[:2], phi[:2])


def test_multilateration_recovers_position_and_clock_bias_with_consistent_covariance():
    rng = np.random.default_rng(5)
    p = geodetic_to_ecef(np.deg2rad(37.4), np.deg2rad(-122.1), 30.0)
    up = p / np.linalg.norm(p)
    dirs = rng.normal(size=(8, 3))
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    dirs[dirs @ up < 0.2] *= -1  # above the horizon
    sats = p + 2.2e7 * dirs
    bias = 3456.7
    rho = np.linalg.norm(sats - p, axis=1) + bias
    np.testing.assert_allclose(multilaterate(sats, rho).x, [*p, bias], atol=1e-6)
    sigma = rng.uniform(2.0, 8.0, 8)
    fixes = [multilaterate(sats, rho + rng.normal(0, sigma), sigma) for _ in range(200)]
    err = np.array([f.x for f in fixes]) - [*p, bias]
    ok, nees = _mean_nees_ok(err, np.array([f.cov for f in fixes]))
    assert ok, nees
    with pytest.raises(GeometryError, match="at least 4"):
        multilaterate(sats[:3], rho[:3])


def test_multilateration_earth_rotation_undoes_sagnac():
    p = geodetic_to_ecef(np.deg2rad(10.0), np.deg2rad(20.0), 0.0)
    rng = np.random.default_rng(6)
    dirs = rng.normal(size=(6, 3))
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    dirs[dirs @ p < 0] *= -1
    sats_rx = p + 2.0e7 * dirs  # positions in the ECEF frame of reception
    tau = np.linalg.norm(sats_rx - p, axis=1) / 299792458.0
    a = 7.2921151467e-5 * tau  # the frame at transmission is rotated by -a about z from reception's
    sats_tx = np.column_stack(
        [
            np.cos(a) * sats_rx[:, 0] - np.sin(a) * sats_rx[:, 1],
            np.sin(a) * sats_rx[:, 0] + np.cos(a) * sats_rx[:, 1],
            sats_rx[:, 2],
        ]
    )
    rho = np.linalg.norm(sats_rx - p, axis=1) + 10.0
    fix = multilaterate(sats_tx, rho, earth_rotation=True)
    np.testing.assert_allclose(fix.x[:3], p, atol=1e-3)
    assert np.linalg.norm(multilaterate(sats_tx, rho).x[:3] - p) > 5.0


def test_dop_hand_computed():
    # four unit lines of sight in ENU: zenith and three at elevation 0 spaced 120 deg in azimuth
    az = np.deg2rad([0.0, 120.0, 240.0])
    e = np.vstack([[0.0, 0.0, 1.0], np.column_stack([np.sin(az), np.cos(az), np.zeros(3)])])
    G = np.column_stack([-e, np.ones(4)])
    # G^T G = diag(1.5, 1.5, .) with the (U, t) block [[1, -1], [-1, 4]]: its inverse is [[4, 1], [1, 1]] / 3
    d = dop_from_geometry(G)
    assert d.hdop == pytest.approx(np.sqrt(2 / 1.5))
    assert d.vdop == pytest.approx(np.sqrt(4 / 3))
    assert d.tdop == pytest.approx(np.sqrt(1 / 3))
    assert d.pdop == pytest.approx(np.sqrt(2 / 1.5 + 4 / 3))
    assert d.gdop == pytest.approx(np.sqrt(2 / 1.5 + 4 / 3 + 1 / 3))
    # the same geometry through ECEF at a receiver on the equator at longitude 0 (E = y, N = z, U = x)
    p = np.array([6378137.0, 0.0, 0.0])
    sats = p + 2e7 * e[:, [2, 0, 1]]
    assert dop(sats, p).gdop == pytest.approx(d.gdop, rel=1e-9)
    with pytest.raises(GeometryError):
        dop_from_geometry(G[:3])


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("with_scale", [False, True])
def test_align_points_recovers_known_transform(dim, with_scale):
    rng = np.random.default_rng(7)
    R = (
        Rotation.random(random_state=8).as_matrix()
        if dim == 3
        else Rotation.from_rotvec([0, 0, 2.5]).as_matrix()[:2, :2]
    )
    t = rng.normal(0, 10, dim)
    s = 1.7 if with_scale else 1.0
    src = rng.normal(0, 5, (12, dim))
    al = align_points(src, s * src @ R.T + t, with_scale=with_scale)
    np.testing.assert_allclose(al.R, R, atol=1e-10)
    np.testing.assert_allclose(al.t, t, atol=1e-9)
    assert al.scale == pytest.approx(s, rel=1e-12)
    assert al.rms < 1e-9
    with pytest.raises(GeometryError):
        align_points(src[:1], src[:1])


def test_align_points_reflection_never_returned():
    src = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    al = align_points(src, src * [1, -1])  # a mirror image: the best rotation, not the reflection
    assert np.linalg.det(al.R) == pytest.approx(1.0)


def test_beacon_pose_two_landmarks_and_covariance():
    lm = BEACONS_2D[:2]
    pose = np.array([1.0, 2.0, -0.7])
    z = range_bearing(pose, lm)
    np.testing.assert_allclose(beacon_pose(lm, z[:2], z[2:]).x, pose, atol=1e-9)
    rng = np.random.default_rng(9)
    sr, sb = 0.1, 0.02
    z4 = range_bearing(pose, BEACONS_2D)
    fixes = [
        beacon_pose(BEACONS_2D, z4[:4] + rng.normal(0, sr, 4), z4[4:] + rng.normal(0, sb, 4), sr, sb)
        for _ in range(RUNS)
    ]
    err = np.array([f.x for f in fixes]) - pose
    ok, nees = _mean_nees_ok(err, np.array([f.cov for f in fixes]))
    assert ok, nees
    with pytest.raises(GeometryError, match="at least 2"):
        beacon_pose(lm[:1], z[:1], z[2:3])
    with pytest.raises(GeometryError, match="coincide"):
        beacon_pose([[1, 1], [1, 1]], [1, 1], [0, 1])


def test_virtual_beacons_reproduce_earlier_ranges_and_bearings():
    rng = np.random.default_rng(10)
    now = np.array([4.0, -2.0, 0.9])
    then = now + np.column_stack([rng.normal(0, 2, (4, 2)), rng.normal(0, 0.3, 4)])
    r_then = np.linalg.norm(then[:, :2] - BEACONS_2D, axis=1)
    d = earlier_in_current(then, now)
    vb = virtual_beacons(BEACONS_2D, d, now[2])
    np.testing.assert_allclose(np.linalg.norm(now[:2] - vb, axis=1), r_then, atol=1e-12)
    np.testing.assert_allclose(trilaterate(vb, r_then).x, now[:2], atol=1e-9)
    phi_then = np.array([bearings_from(p, b[None])[0] for p, b in zip(then, BEACONS_2D, strict=True)])
    np.testing.assert_allclose(triangulate(vb, virtual_bearings(phi_then, d)).x, now, atol=1e-8)


def test_robust_variants_reject_an_outlier():
    rng = np.random.default_rng(11)
    b = rng.uniform(-30, 30, (8, 2))
    p = np.array([2.0, -3.0])
    r = np.linalg.norm(p - b, axis=1) + rng.normal(0, 0.05, 8)
    r[3] += 15.0
    fix = ransac_trilaterate(b, r, 0.05, np.random.default_rng(0))
    assert not fix.inliers[3] and fix.inliers.sum() == 7
    assert np.linalg.norm(fix.x - p) < 0.2
    plain = trilaterate(b, r, 0.05).x
    cauchy = trilaterate(b, r, 0.05, loss="cauchy").x
    assert np.linalg.norm(cauchy - p) < 0.2 < np.linalg.norm(plain - p)
    with pytest.raises(InputError, match="rng"):
        ransac_trilaterate(b, r, 0.05, None)
