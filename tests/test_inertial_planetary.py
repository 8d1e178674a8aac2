"""The Canadian Planetary rover loader, the IMU's clock and mounting found without the reference pose, and
the GNSS-aided INS on the run's first 60 s (a few seconds of CPU), scored against the reference."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from locmap.data.datasets import detect_format, load_recording
from locmap.data.loaders.planetary import load_planetary
from locmap.errors import FormatError
from locmap.geometry import so3
from locmap.inertial import GnssIns, ImuNoise, NavFrame, NavState, course_at, run_aided, static_alignment
from locmap.inertial.calibration import (
    clock_offset,
    course_rate,
    horizontal_candidates,
    up_axis,
    vehicle_axes,
)

SPAN = 8.0


@pytest.fixture(scope="module")
def rec(data):
    return load_recording("planetary3", data_dir=data)


def _box(x, n):
    return np.convolve(np.convolve(x, np.ones(n) / n, "same"), np.ones(n) / n, "same")


def test_loader_streams_frames_and_clocks(rec, data):
    assert detect_format(data / "imu_gnss/canadian_planetary_run3") == "planetary"
    assert len(rec["imu"]) == 73453 and len(rec["gnss"]) == 7344 and len(rec.groundtruth) == 800
    assert "unknown" in rec.metadata["imu_clock"] and "NOT a receiver" in rec.metadata["gnss_synthetic"]
    # the first fix is the ENU origin
    np.testing.assert_allclose(rec["gnss"]["xyz"][0], 0.0, atol=1e-6)
    # UTM -> ENU fitted on the receiver's 7344 fixes given in both systems: sub-millimetre, and its rotation
    # is the grid convergence at this point (-(lon - lon0) sin lat = 1.146 deg for UTM zone 18's lon0 = -75)
    fit = rec.metadata["utm_fit"]
    lat, lon, _ = rec.metadata["enu_origin"]
    assert fit["rms_m"] < 1e-3
    assert fit["rotation_deg"] == pytest.approx(
        -np.degrees((lon - np.radians(-75.0)) * np.sin(lat)), abs=0.01
    )
    # the synthetic GNSS is the reference plus ~5 m noise: on the reference's clock its error is ~5 m per axis
    syn, gt = rec["gnss_synthetic"], rec.groundtruth
    x = np.column_stack([np.interp(gt.t, syn.t, syn["xyz"][:, i]) for i in range(3)])
    spread = np.std(x - gt.xyz, axis=0)
    assert np.all((spread > 3.0) & (spread < 7.0)), spread


def test_loader_names_a_bad_line(tmp_path, data):
    src = data / "imu_gnss/canadian_planetary_run3"
    (tmp_path / "imu_planetary.mat").symlink_to(src / "imu_planetary.mat")
    lines = (src / "gps-latlong.txt").read_text().splitlines()[:5]
    lines[3] = "1.5e9,45.5,oops,25.0"
    (tmp_path / "gps-latlong.txt").write_text("\n".join(lines) + "\n")
    with pytest.raises(FormatError, match=r"gps-latlong.txt:4"):
        load_planetary(tmp_path)


def _reference_mounting(rec, offset):
    """R_ref_imu by Procrustes of the reference's body rates on the gyro's (a check only)."""
    gt, imu = rec.groundtruth, rec["imu"]
    t = imu.t + offset
    rot = so3.to_scipy(gt.quat)
    rates = (rot[:-1].inv() * rot[1:]).as_rotvec() / np.diff(gt.t)[:, None]
    k = np.searchsorted(t, gt.t)
    gyro = np.array([imu["gyro"][a:b].mean(0) for a, b in zip(k[:-1], k[1:], strict=True)])
    return Rotation.align_vectors(rates, gyro)[0].as_matrix()


def test_clock_and_mounting_without_the_reference_then_run_the_first_minute(rec):
    imu, gnss, gt = rec["imu"], rec["gnss"], rec.groundtruth
    up = up_axis(imu["accel"][:200])
    grid, rate = course_rate(gnss.t, gnss["xyz"], min_speed=0.1, span=SPAN)
    n = int(SPAN * 200)
    fit = clock_offset(imu.t, _box(imu["gyro"] @ up, n), grid, rate, (-10.0, 10.0))
    # against the reference's own yaw rate, smoothed alike, the IMU's clock offset is 0.50 s; the course
    # turns later than the heading (by ~0.28 s on the reference itself), so the receiver's course says
    # 0.81 s: within 0.4 s
    tt = np.arange(gt.t[0], gt.t[-1], 0.1)
    yaw = np.interp(tt, gt.t, np.unwrap(gt.planar[:, 2]))
    k = int(SPAN / 0.2)
    ref_rate = np.full(tt.shape, np.nan)
    ref_rate[k:-k] = (yaw[2 * k :] - yaw[: -2 * k]) / (2 * k * 0.1)
    ref = clock_offset(imu.t, _box(imu["gyro"] @ up, n), tt, ref_rate, (-10.0, 10.0))
    assert fit.correlation > 0.9 and ref.correlation > 0.95
    assert abs(fit.offset - ref.offset) < 0.4
    # gravity gives the up axis: in the reference's body frame it is the reference's own up at the start
    # (the rover stands tilted by ~3 deg) to within 3 deg
    R_ref_imu = _reference_mounting(rec, ref.offset)
    up_ref = so3.quat_to_matrix(gt.quat[0]).T @ np.array([0.0, 0.0, 1.0])
    assert np.degrees(np.arccos(R_ref_imu @ up @ up_ref)) < 3.0

    frame = NavFrame(*rec.metadata["enu_origin"], earth_rate=False)
    t = imu.t + fit.offset
    noise = ImuNoise(0.044, 0.0025, 1e-3, 1e-4)
    fixes = (np.arange(len(gnss)) % 20 == 0) & (gnss.t < t[0] + 60.0)
    inside = t < t[0] + 60.0
    results = {}
    for forward in horizontal_candidates(up):
        R_bv = vehicle_axes(up, forward)
        t_c = t[0] + 3.0
        turned = np.sum(imu["gyro"][: np.searchsorted(t, t_c)] @ up) / 200.0
        yaw0 = course_at(gnss.t, gnss["xyz"], t_c) - turned
        a = static_alignment(imu["gyro"][:200], imu["accel"][:200], yaw0, frame, forward=R_bv[:, 0])
        p0 = np.array([np.interp(t[0], gnss.t, gnss["xyz"][:, i]) for i in range(3)])
        sigma = np.r_[[1.0] * 3, [0.2] * 3, np.radians([2.0, 2.0, 10.0]), [0.05] * 3, [2e-3] * 3]
        filt = GnssIns(frame, NavState(p0, np.zeros(3), a.R), np.diag(sigma**2), noise, t0=t[0] - 0.005,
                       bg=a.bg, record=True)  # fmt: skip
        out = run_aided(filt, t[inside], imu["gyro"][inside], imu["accel"][inside], gnss.t[fixes],
                        gnss["xyz"][fixes], np.diag([0.6, 0.6, 1.2]) ** 2, nhc_std=0.05,
                        R_body_vehicle=R_bv)  # fmt: skip
        results[tuple(forward)] = (np.nanmean(out.gnss_nis), out.track, R_bv)
    forward = min(results, key=lambda f: results[f][0])
    nis, track, R_bv = results[forward]
    # the smallest-NIS candidate (they lie 90 deg apart) is the reference's forward axis, IMU -y, within
    # 10 deg: the rest is the rover's tilt at the start (levelled out of the candidate) and the mount's yaw
    assert np.degrees(np.arccos(R_bv[:, 0] @ R_ref_imu[0])) < 10.0
    # the receiver's fixes are good to ~0.6 m: the NIS of a consistent setting is O(1) (chi2(3) mean 3)
    assert 0.3 < nis < 3.0
    # over the first minute the INS stays within 1.2 m horizontally of the reference (the receiver alone:
    # 0.975 m over the whole run, plus the antenna's unknown lever arm)
    q = gt.t[(gt.t > track.t[0]) & (gt.t < track.t[-1])]
    p = np.column_stack([np.interp(q, track.t, track.p[:, i]) for i in range(2)])
    err = p - gt.xyz[np.isin(gt.t, q), :2]
    assert np.sqrt(np.mean(np.sum(err**2, axis=1))) < 1.2
