"""EKF/UKF localization: calibrated motion, the first fix, the pipelines on MR.CLAM and the simulator."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from conftest import platform_settings
from locmap.cli import main
from locmap.data.datasets import load_recording
from locmap.data.disk import write_recording
from locmap.data.sim import LandmarkSensorConfig, demo_scenario
from locmap.errors import GeometryError, SettingsError
from locmap.estimation.jacobians import check_jacobians
from locmap.localization.calibration import CommandCalibration
from locmap.localization.ekf import first_fix, pose_from_landmarks
from locmap.models.sensors import RangeBearing
from locmap.pipelines import ekf_localization, ukf_localization
from locmap.pipelines.runner import score_result

# the simulator's wheel slip (k = 1e-4 m^2/m per wheel, b = 0.235 m) as unicycle input noise
SIM = {
    "calibrate": False,
    "lag": 0.0,
    "alpha": [0.0, 2 * 1e-4 / 0.235**2, 0.5e-4, 0.0],
    "range_std": 0.1,
    "bearing_std": math.radians(2.0),
}


def _run(pipeline, rec, **settings):
    res = pipeline.PIPELINE.run(
        rec, platform_settings(pipeline.PIPELINE, settings), np.random.default_rng(0), lambda it, **k: it
    )
    return res, score_result(res, rec.groundtruth).metrics


def test_calibrated_step_jacobians_match_finite_differences():
    step = CommandCalibration().step(0.05)
    for x, u in [
        ([1.0, -2.0, 0.3, 0.9, 0.8, 0.02, 0.5, 0.6], [0.01, 0.02]),
        ([0, 0, 3.1, 1.1, 0.6, -0.1, 1.2, 0.5], [0.03, -0.4]),
        ([0, 0, 3.1, 1.1, 0.6, -0.1, 1.2, 0.5], [0.0, -0.4]),  # in place: k_s
    ]:
        assert check_jacobians(step, np.array(x), np.array(u)).passed


def test_calibrated_step_moves_by_the_scaled_command():
    step = CommandCalibration(bias_tau=1.0).step(0.5)
    x = step.f(np.array([0.0, 0.0, 0.0, 0.5, 0.5, 0.2, 0.3, 0.7]), np.array([1.0, 0.0]))
    # an arc of length 0.5 turning by 0.1: radius 5
    assert x[:3] == pytest.approx([5 * math.sin(0.1), 5 * (1 - math.cos(0.1)), 0.1])
    assert x[5] == pytest.approx(0.2 * math.exp(-0.5))
    # turning at |omega| = 0.4 rad/s slows the speed by c_v |omega| = 0.12; in place k_s scales the turn
    x = step.f(np.array([0.0, 0.0, 0.0, 1.0, 0.5, 0.0, 0.3, 0.7]), np.array([1.0, 0.2]))
    assert x[2] == pytest.approx(0.1) and np.hypot(x[0], x[1]) == pytest.approx(0.88 * np.sinc(0.05 / np.pi))
    x = step.f(np.array([0.0, 0.0, 0.0, 1.0, 0.5, 0.0, 0.3, 0.7]), np.array([0.0, 0.2]))
    assert x[:3] == pytest.approx([0.0, 0.0, 0.14])


def test_pose_from_landmarks_recovers_the_pose_from_exact_readings():
    pose = np.array([1.0, 2.0, 2.9])
    lm = np.array([[3.0, 1.0], [0.0, 5.0], [4.0, 4.0]])
    fix = pose_from_landmarks(lm, RangeBearing().h(pose, lm), np.diag([0.01, 1e-4]))
    assert fix.mean == pytest.approx(pose, abs=1e-9)
    with pytest.raises(GeometryError):
        pose_from_landmarks(lm[:1], RangeBearing().h(pose, lm[:1]), np.eye(2))


def test_first_fix_drops_an_inconsistent_reading():
    pose = np.array([0.5, -1.0, 0.4])
    lm = np.array([[3.0, 1.0], [0.0, 5.0], [4.0, 4.0], [-3.0, -2.0]])
    z = RangeBearing().h(pose, lm)
    z[1, 0] += 2.0  # a wrong range
    R = np.diag([0.05**2, 0.01**2])
    j, _, fix = first_fix(np.arange(4.0) * 0.1, [1, 2, 3, 4], z, [1, 2, 3, 4], lm, R, 5.0, 3)
    assert j == 3 and fix.mean == pytest.approx(pose, abs=1e-6)


def test_ekf_localization_on_a_minute_of_mrclam7(data, tmp_path, capsys):
    rec = load_recording("mrclam7", robot=1, data_dir=data)
    t0 = rec.span[0] + 100.0
    res, m = _run(ekf_localization, rec.between(t0, t0 + 60.0))
    assert m["ate_rmse_m"] < 0.3
    assert res.counters["used"] > 50 and res.counters["unknown_id"] == 0
    assert (
        np.all(np.diff(res.t) > 0) and np.max(np.diff(res.t)) < 0.5
    )  # epochs come with events; the log has gaps


def test_cli_run_on_a_folder_by_path_agrees_with_eval_ape(data, tmp_path, capsys):
    rec = load_recording("mrclam7", robot=2, data_dir=data)
    t0 = rec.span[0] + 100.0
    folder = write_recording(rec.between(t0, t0 + 60.0), tmp_path / "excerpt")
    out = tmp_path / "run"
    args = ["run", "ekf-localization", "--dataset", str(folder), "--out", str(out), "--no-report"]
    assert main(args) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    capsys.readouterr()
    gt, est = str(out / "groundtruth.tum"), str(out / "estimate.tum")
    assert main(["eval", "ape", "--ref", gt, "--est", est, "--align", "none"]) == 0
    text = capsys.readouterr().out
    rmse = float(text.split("rmse")[1].split()[0])
    assert rmse == pytest.approx(metrics["ate_rmse_m"], rel=1e-4)
    # a cold start 100 s into the run: the first fix from three landmarks at 4-6 m is off by ~0.5 m
    assert metrics["ate_rmse_m"] < 0.4 and metrics["counters"]["used"] > 50


def test_simulated_ekf_and_ukf_are_consistent_over_seeded_runs():
    nees = {"ekf": [], "ukf": []}
    for seed in range(3):
        rec = demo_scenario(seed=seed, duration=60.0)
        for name, pipeline in (("ekf", ekf_localization), ("ukf", ukf_localization)):
            _, m = _run(pipeline, rec, **SIM)
            assert m["ate_rmse_m"] < 0.3
            nees[name].append(m["nees_mean"])
    for values in nees.values():
        # mean NEES of a 3-state pose: chi-square with 3 dof has mean 3; seeded runs, generous band
        assert 1.5 < np.mean(values) < 5.0


def test_gating_counts_every_reading_and_holds_the_error_with_outliers():
    sensor = LandmarkSensorConfig(rate=5.0, max_range=8.0, fov=math.pi)
    rec = demo_scenario(seed=4, duration=60.0, sensors=(sensor,))
    total = len(rec["landmarks"]["id"])
    clean, m_clean = _run(ekf_localization, rec, **SIM)
    dirty, m_dirty = _run(ekf_localization, rec, **SIM, outliers=0.1)
    c = dirty.counters
    assert c["used"] + c["gated_out"] + c["unknown_id"] + c["before_fix"] == total
    assert c["gated_out"] > 0.08 * total
    assert m_dirty["ate_rmse_m"] < 1.2 * m_clean["ate_rmse_m"] + 0.01


def test_smoothing_beats_filtering_on_the_simulator():
    rec = demo_scenario(seed=1, duration=60.0)
    _, filt = _run(ekf_localization, rec, **SIM)
    _, smooth = _run(ekf_localization, rec, **SIM, smooth=True)
    assert smooth["ate_rmse_m"] < filt["ate_rmse_m"]


def test_bad_settings_are_refused():
    rec = demo_scenario(seed=0, duration=5.0)
    with pytest.raises(SettingsError):
        _run(ekf_localization, rec, init="magic")
    with pytest.raises(SettingsError):
        _run(ukf_localization, rec, smooth=True)
