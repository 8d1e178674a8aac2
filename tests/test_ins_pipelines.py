"""The ``gnss-ins`` and ``strapdown`` pipelines on the planetary rover's first minute (a few seconds of CPU),
through the runner: the run folder, the calibration found without the reference (checked against it), the
accuracy against the receiver alone, a simulated outage against holding the last fix, and the free drift."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from locmap.data.datasets import load_recording
from locmap.geometry import so3
from locmap.inertial.calibration import clock_offset, up_axis
from locmap.pipelines import runner
from locmap.pipelines.registry import get

SPAN_S = 60.0


@pytest.fixture(scope="module")
def rec(data):
    return load_recording("planetary3", data_dir=data).excerpt(0.0, SPAN_S)


@pytest.fixture(scope="module")
def run_folder(rec, tmp_path_factory):
    out = tmp_path_factory.mktemp("gnss_ins") / "run"
    metrics = runner.run(get("gnss-ins"), rec, {}, out, dataset="planetary3", report=False)
    return out, metrics


def _horizontal_rmse(x, truth):
    return float(np.sqrt(np.mean(np.sum((x - truth)[:, :2] ** 2, axis=1))))


def _reference_clock_and_mounting(rec):
    """The IMU's clock offset against the reference's own yaw rate and R_ref_imu by Procrustes of the
    reference's body rates on the gyro's: the checks, from the reference."""
    gt, imu = rec.groundtruth, rec["imu"]
    up = up_axis(imu["accel"][:200])
    n = 1600
    box = np.ones(n) / n
    yaw_rate = np.convolve(np.convolve(imu["gyro"] @ up, box, "same"), box, "same")
    tt = np.arange(gt.t[0], gt.t[-1], 0.1)
    yaw = np.interp(tt, gt.t, np.unwrap(gt.planar[:, 2]))
    k = 40
    ref_rate = np.full(tt.shape, np.nan)
    ref_rate[k:-k] = (yaw[2 * k :] - yaw[: -2 * k]) / (2 * k * 0.1)
    offset = clock_offset(imu.t, yaw_rate, tt, ref_rate, (-10.0, 10.0)).offset
    rot = so3.to_scipy(gt.quat)
    rates = (rot[:-1].inv() * rot[1:]).as_rotvec() / np.diff(gt.t)[:, None]
    j = np.searchsorted(imu.t + offset, gt.t)
    gyro = np.array([imu["gyro"][a:b].mean(0) for a, b in zip(j[:-1], j[1:], strict=True)])
    ok = np.all(np.isfinite(gyro), axis=1)
    return offset, Rotation.align_vectors(rates[ok], gyro[ok])[0].as_matrix()


def test_gnss_ins_run_folder_calibration_and_accuracy(rec, run_folder):
    out, m = run_folder
    assert m["kind"] == "pose3" and m["frame"] == "enu" and m["ate_alignment"] == "none"
    lat, lon, h = rec.metadata["enu_origin"]
    assert m["origin"] == pytest.approx(
        {"lat_deg": np.degrees(lat), "lon_deg": np.degrees(lon), "height_m": h}
    )
    st = np.load(out / "states.npz")
    labels, units = list(st["labels"]), list(st["units"])
    assert (
        labels[:6] == ["ba_x", "ba_y", "ba_z", "bg_x", "bg_y", "bg_z"]
        and units[:6] == ["m/s^2"] * 3 + ["rad/s"] * 3
    )
    assert labels[12] == "imu_clock_offset" and units[12] == "s"
    np.testing.assert_allclose(st["values"][:, 12], m["imu_clock_offset_s"])
    # the calibration, found from the IMU and the receiver alone, against the reference: the clock offset
    # (the course turns after the heading, ~0.3 s on the reference itself) and the forward axis
    offset, R_ref_imu = _reference_clock_and_mounting(rec)
    assert abs(m["imu_clock_offset_s"] - offset) < 0.5, (m["imu_clock_offset_s"], offset)
    R_bv = np.asarray(m["mounting_R_body_vehicle"])
    # (on one minute, mostly turning about the vertical, the reference fixes the forward axis to ~15 deg:
    # the candidate chosen, 90 deg from the others, is the one nearest it)
    assert np.degrees(np.arccos(R_bv[:, 0] @ R_ref_imu[0])) < 20.0
    assert json.loads((out / "metrics.json").read_text())["mounting_rpy_deg"] == m["mounting_rpy_deg"]
    # the lever arm's sign from the GNSS NIS over the first minute, not the reference: the smaller NIS wins
    nis = m["lever_arm_nis"]
    stated = np.asarray(rec.metadata["synthetic_lever_arm_m"])
    sign = 1.0 if nis["+stated"] <= nis["-stated"] else -1.0
    np.testing.assert_allclose(m["lever_arm_m"], sign * stated)
    # better than the receiver alone on the same minute (0.95 m); measured 0.63 m
    gt, g = rec.groundtruth, rec["gnss"]
    x = np.column_stack([np.interp(gt.t, g.t, g["xyz"][:, i]) for i in range(3)])
    receiver = _horizontal_rmse(x, gt.xyz)
    assert m["horizontal_rmse_m"] < min(0.8, receiver - 0.15), (m["horizontal_rmse_m"], receiver)
    assert m["rotation_rmse_rad"] < np.radians(15.0)
    # GNSS NIS of a consistent filter: chi2(3) mean 3 (the receiver's errors are heavy-tailed: a loose band)
    assert 1.5 < m["gnss_nis_mean"] < 5.0 and m["counters"]["gnss_fixes_used"] == pytest.approx(SPAN_S, abs=2)


def test_outage_drift_is_scored_and_beats_holding_the_last_fix(rec):
    p = get("gnss-ins")
    start, length = 30.0, 15.0
    result = p.run(rec, p.resolve({"outages": [[start, length]]}), None, lambda it, **k: it)
    t0 = rec.span[0] + start
    assert result.scoring["outages"] == [[t0, t0 + length]]
    scores = runner.score_result(result, rec.groundtruth)
    (w,) = scores.metrics["outages"]
    gt = rec.groundtruth
    end = gt.interpolate(np.array([t0 + length])).xyz[0]
    held = np.array([np.interp(t0, rec["gnss"].t, rec["gnss"]["xyz"][:, i]) for i in range(2)])
    hold = float(np.hypot(*(end[:2] - held)))
    # the rover drives ~5 m in the gap: holding the last fix is that far off; NHC + IMU keep within 2 m
    assert w["end_error_m"] < min(2.0, 0.5 * hold), (w, hold)
    assert w["max_error_m"] >= w["end_error_m"] and w["start_error_m"] < 1.0
    assert result.counters["gnss_fixes_used"] == pytest.approx(SPAN_S - length, abs=2)


def test_smoother_and_zero_velocity_updates(rec):
    p = get("gnss-ins")
    filt = runner.score_result(p.run(rec, p.resolve({}), None, lambda it, **k: it), rec.groundtruth)
    result = p.run(rec, p.resolve({"smooth": True, "zupt": True}), None, lambda it, **k: it)
    smooth = runner.score_result(result, rec.groundtruth)
    assert result.extra_metrics["estimate"] == "smoothed"
    assert smooth.metrics["horizontal_rmse_m"] <= filt.metrics["horizontal_rmse_m"] + 0.02
    # the rover stands still for its first second: the detector finds it (its 0.5 s window blurs the
    # edge by 0.25 s), the updates run at the constraint rate, 10 Hz
    assert 5 <= result.counters["zupt_updates"] <= 13


def test_strapdown_drifts_and_its_covariance_grows(rec, tmp_path):
    out = tmp_path / "run"
    m = runner.run(get("strapdown"), rec, {"duration": 30.0}, out, dataset="planetary3", report=False)
    assert m["kind"] == "pose3" and m["frame"] == "enu"
    # free inertial navigation for 30 s from a consumer IMU: metres off at the end (measured 6.8 m), growing
    npz = np.load(out / "estimate.npz")
    assert npz["t"][-1] - npz["t"][0] == pytest.approx(30.0, abs=0.1)
    assert (
        m["final_position_error_m"] > 3.0 and m["final_position_error_m"] > 2 * m["horizontal_rmse_m"] - 1.0
    )
    sigma = np.sqrt(np.trace(npz["cov"][:, :2, :2], axis1=1, axis2=2))
    assert sigma[-1] > 10 * sigma[len(sigma) // 10]
    # the error stays inside the propagated 3-sigma bounds most of the time: the stated noise explains it
    assert m["three_sigma_coverage"] > 0.8
