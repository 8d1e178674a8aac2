"""The simulated sensors against their settings: noise covariance, field of view, missed and false detections,
outliers, GNSS dropouts; and dead reckoning on simulated wheels against the propagated covariance (NEES)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from locmap.data.sim import (
    BeaconSensorConfig,
    GnssConfig,
    LandmarkSensorConfig,
    RobotConfig,
    default_world,
    simulate,
)
from locmap.geometry.angles import wrap


def simulated(sensors, seed=0, duration=120.0, robot=None):
    rng = np.random.default_rng(seed)
    world = default_world(rng)
    return simulate(world, robot or RobotConfig(), sensors, duration, rng)


def true_poses(rec, t):
    """Ground-truth poses at the (odometry-clock) times ``t``."""
    gt = rec.groundtruth
    idx = np.searchsorted(gt.t, t)
    np.testing.assert_allclose(gt.t[idx], t)
    return gt.planar[idx]


def sensor_pose(poses, offset):
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    ox, oy, oth = offset
    return np.column_stack([poses[:, 0] + c * ox - s * oy, poses[:, 1] + s * ox + c * oy, poses[:, 2] + oth])


def per_detection(stream, rec, offset):
    """Sensor pose (D, 3) of each detection and the event it belongs to."""
    counts = np.diff(stream.offsets)
    event = np.repeat(np.arange(len(stream)), counts)
    return sensor_pose(true_poses(rec, stream.t), offset)[event], event


def truth_readings(rec, stream, offset):
    """Noise-free range and bearing of each detection's true landmark (clutter rows are NaN)."""
    s, _ = per_detection(stream, rec, offset)
    rows = rec.landmarks.index(stream["true_id"])
    lm = np.where((rows >= 0)[:, None], rec.landmarks.xy[rows], np.nan)
    d = lm - s[:, :2]
    return np.hypot(d[:, 0], d[:, 1]), wrap(np.arctan2(d[:, 1], d[:, 0]) - s[:, 2])


def test_range_bearing_noise_has_the_configured_covariance():
    cfg = LandmarkSensorConfig(std=(0.2, 0.05), offset=(0.1, -0.05, 0.2), max_range=7.0)
    rec = simulated([cfg])
    obs = rec["landmarks"]
    r, b = truth_readings(rec, obs, cfg.offset)
    e = np.column_stack([obs["range"] - r, wrap(obs["bearing"] - b)])
    n = len(e)
    assert n > 2000
    C = np.cov(e.T)
    np.testing.assert_allclose(np.diag(C), np.square(cfg.std), rtol=4 * np.sqrt(2 / n))
    assert abs(C[0, 1] / np.sqrt(C[0, 0] * C[1, 1])) < 4 / np.sqrt(n)
    assert np.all(np.abs(e.mean(axis=0)) < 4 * np.array(cfg.std) / np.sqrt(n))
    assert np.all(obs["id"] == obs["true_id"]) and not np.any(obs["outlier"])
    # within a scan the detections come ordered by bearing
    for i in range(0, len(obs), 37):
        assert np.all(np.diff(obs.row(i)["bearing"]) >= 0)


def test_field_of_view_range_and_missed_detections():
    cfg = LandmarkSensorConfig(
        max_range=6.0, min_range=0.5, fov=np.deg2rad(120), p_detect=0.7, std=(1e-3, 1e-4)
    )
    rec = simulated([cfg], seed=1)
    obs = rec["landmarks"]
    s = sensor_pose(true_poses(rec, obs.t), cfg.offset)
    d = rec.landmarks.xy[None, :, :] - s[:, None, :2]  # (E, M, 2)
    rng_, bearing = np.hypot(d[..., 0], d[..., 1]), wrap(np.arctan2(d[..., 1], d[..., 0]) - s[:, 2:3])
    visible = (rng_ >= 0.5) & (rng_ <= 6.0) & (np.abs(bearing) <= np.deg2rad(60))
    detected = np.zeros_like(visible)
    event = np.repeat(np.arange(len(obs)), np.diff(obs.offsets))
    detected[event, rec.landmarks.index(obs["true_id"])] = True
    assert not np.any(detected & ~visible)  # nothing outside the field of view or the range interval
    n = visible.sum()
    assert n > 800
    rate = detected.sum() / n
    assert abs(rate - 0.7) < 4 * np.sqrt(0.7 * 0.3 / n)


def test_clutter_and_outliers_match_their_rates():
    cfg = LandmarkSensorConfig(max_range=8.0, fov=np.pi, clutter_rate=1.5, p_outlier=0.1, report_ids=False)
    rec = simulated([cfg], seed=2)
    obs = rec["landmarks"]
    assert np.all(obs["id"] == -1)  # identities hidden
    event = np.repeat(np.arange(len(obs)), np.diff(obs.offsets))
    clutter = obs["true_id"] == -1
    counts = np.bincount(event[clutter], minlength=len(obs))
    E = len(obs)
    assert abs(counts.mean() - 1.5) < 4 * np.sqrt(1.5 / E)
    assert counts.var(ddof=1) / counts.mean() == pytest.approx(1.0, abs=4 * np.sqrt(2 / E))  # Poisson
    # false detections are spread over the field of view and the range interval
    assert np.all((obs["range"][clutter] >= 0.1) & (obs["range"][clutter] <= 8.0))
    assert np.all(np.abs(obs["bearing"][clutter]) <= np.pi / 2)
    assert stats.kstest(obs["bearing"][clutter], stats.uniform(-np.pi / 2, np.pi).cdf).pvalue > 1e-3
    # outliers among the true detections
    real = ~clutter
    n = real.sum()
    frac = obs["outlier"][real].mean()
    assert abs(frac - 0.1) < 4 * np.sqrt(0.09 / n)
    r, b = truth_readings(rec, obs, cfg.offset)
    good = real & ~obs["outlier"]
    assert np.all(np.abs(obs["range"][good] - r[good]) < 6 * cfg.std[0])
    assert (
        np.mean(np.abs(obs["range"][real & obs["outlier"]] - r[real & obs["outlier"]]) > 6 * cfg.std[0]) > 0.8
    )


def test_beacon_ranges():
    cfg = BeaconSensorConfig(rate=2.0, std=0.3, offset=(0.2, 0.0, 0.0), max_range=25.0, p_detect=0.8)
    rec = simulated([cfg], seed=3)
    obs = rec["beacons"]
    s, _ = per_detection(obs, rec, cfg.offset)
    xy = rec.beacons.xy[rec.beacons.index(obs["id"])]
    e = obs["range"] - np.hypot(*(xy - s[:, :2]).T)
    n = len(e)
    assert np.var(e, ddof=1) == pytest.approx(0.09, rel=4 * np.sqrt(2 / n))
    assert set(np.unique(obs["id"])) <= set(rec.beacons.ids)
    visible = np.hypot(
        *(rec.beacons.xy[None] - sensor_pose(true_poses(rec, obs.t), cfg.offset)[:, None, :2]).T
    )
    n_visible = (visible <= 25.0).sum()
    assert abs(n / n_visible - 0.8) < 4 * np.sqrt(0.16 / n_visible)


def test_gnss_noise_and_dropouts():
    cfg = GnssConfig(
        rate=2.0, std=(0.5, 0.8, 1.5), offset=(0.3, 0.1, 0.0), p_drop=0.2, outages=((30.0, 50.0),)
    )
    rec = simulated([cfg], seed=4, duration=300.0)
    fixes = rec["gnss"]
    assert not np.any((fixes.t >= 30.0) & (fixes.t < 50.0))
    expected = (601 - 40) * 0.8
    assert abs(len(fixes) - expected) < 4 * np.sqrt((601 - 40) * 0.16)
    s = sensor_pose(true_poses(rec, fixes.t), cfg.offset)
    e = fixes["xyz"] - np.column_stack([s[:, :2], np.zeros(len(s))])
    n = len(e)
    C = np.cov(e.T)
    np.testing.assert_allclose(np.diag(C), np.square(cfg.std), rtol=4 * np.sqrt(2 / n))
    np.testing.assert_allclose(fixes["cov"][0], np.diag(np.square(cfg.std)))
    assert fixes["cov"].shape == (n, 3, 3)


def test_dead_reckoning_covariance_is_consistent():
    """100 seeded runs: NEES of wheel dead reckoning, P = F P F^T + G U G^T, inside the chi-square bounds.

    The slip is small enough for the linearization to hold: with k = 2e-5 the along-track shortening from
    the heading error, L theta^2 / 2, rivals the along-track deviation, and this banana lifts the NEES out
    of the band.
    """
    k, runs, duration = 1e-6, 100, 20.0
    robot = RobotConfig(k_left=k)
    drive = robot.drive
    recs = [simulated([], seed=100 + i, duration=duration, robot=robot) for i in range(runs)]
    wheels = np.stack(
        [np.column_stack([r["wheels"]["left"], r["wheels"]["right"]]) for r in recs]
    )  # (R, N, 2)
    truth = np.stack([r.groundtruth.planar for r in recs])  # (R, N + 1, 3)
    est = truth[:, 0].copy()
    P = np.zeros((runs, 3, 3))
    lo, hi = stats.chi2.ppf([0.0005, 0.9995], 3 * runs) / runs
    means = []
    for step in range(wheels.shape[1]):
        u = wheels[:, step]
        F, G = drive.jacobians(est, u)
        U = drive.input_noise(u, k)
        P = F @ P @ F.transpose(0, 2, 1) + G @ U @ G.transpose(0, 2, 1)
        est = drive.f(est, u)
        if (step + 1) % 50 == 0:
            e = truth[:, step + 1] - est
            e[:, 2] = wrap(e[:, 2])
            means.append(np.mean(np.einsum("ri,rij,rj->r", e, np.linalg.inv(P), e)))
    assert all(lo < m < hi for m in means), (means, lo, hi)
    # the same dead reckoning on a robot with a systematic error is far outside the bounds
    biased = RobotConfig(k_left=k, E_d=1.01)
    e_final = []
    for i in range(20):
        rec = simulated([], seed=300 + i, duration=duration, robot=biased)
        x = rec.groundtruth.planar[0]
        for u in np.column_stack([rec["wheels"]["left"], rec["wheels"]["right"]]):
            x = drive.f(x, u)
        e_final.append(wrap(x[2] - rec.groundtruth.planar[-1, 2]))
    sigma_theta = np.sqrt(np.mean(P[:, 2, 2]))
    assert abs(np.mean(e_final)) > 3 * sigma_theta
