"""The dead-reckoning pipeline on 60 s excerpts of each dataset, and exactly on a noiseless simulation."""

from __future__ import annotations

import json

import numpy as np
import pytest

from locmap.data.datasets import load_recording
from locmap.data.sim import RobotConfig, default_world, simulate
from locmap.errors import SettingsError
from locmap.pipelines import runner
from locmap.pipelines.dead_reckoning import PIPELINE


def _run(rec, tmp_path, name="ds", **settings):
    metrics = runner.run(PIPELINE, rec, settings, tmp_path / "out", dataset=name, report=False, force=True)
    est = np.load(tmp_path / "out" / "estimate.npz")
    return metrics, est


@pytest.mark.parametrize(
    ("dataset", "robot", "odometry", "drive"),
    [
        ("mrclam7", 3, "velocity", "unicycle"),
        ("plaza1", None, "increments", "unicycle"),
        ("mines1", None, "ticks", "differential"),
        ("victoria-park", None, "speed_steering", "ackermann"),
    ],
)
def test_pipeline_on_a_minute_of_each_dataset(data, tmp_path, dataset, robot, odometry, drive):
    rec = load_recording(dataset, robot=robot, data_dir=data)
    t0 = rec.span[0]
    rec = rec.between(t0 + 10.0, t0 + 70.0)
    metrics, est = _run(rec, tmp_path, dataset, init="truth" if rec.groundtruth is not None else "origin")
    assert metrics["counters"]["odometry"] == odometry and metrics["counters"]["drive"] == drive
    assert np.max(np.diff(est["t"])) <= 0.1 + 1e-9
    sigma = np.sqrt(np.trace(est["cov"][:, :2, :2], axis1=1, axis2=2))
    assert sigma[-1] > 2 * sigma[0]  # without updates the uncertainty grows
    if rec.groundtruth is not None:
        assert metrics["final_position_error_m"] < 0.05 * metrics["reference_path_length_m"] + 0.5
    if dataset == "victoria-park":
        assert "final_position_error_m" in metrics  # against the aligned GNSS


def test_plaza_init_truth_follows_the_truth(data, tmp_path):
    """Plaza1's truth heading integrates the odometry's increments: from the truth start the error stays
    small (the full 1.9 km run: 1.9 m RMSE, evidence/dead_reckoning.py)."""
    rec = load_recording("plaza1", data_dir=data)
    rec = rec.between(rec.span[0], rec.span[0] + 300.0)
    metrics, _ = _run(rec, tmp_path, init="truth")
    assert metrics["ate_rmse_m"] < 1.5
    assert metrics["heading_rmse_rad"] < 1e-3


def test_noiseless_simulation_is_reproduced_exactly(tmp_path):
    rng = np.random.default_rng(0)
    rec = simulate(default_world(rng), RobotConfig(k_left=0.0), (), 30.0, rng)
    for odometry in ("wheels", "velocity"):
        metrics, est = _run(rec, tmp_path, odometry=odometry, init="truth", alpha=[1e-4] * 4)
        assert metrics["ate_rmse_m"] < 1e-9 and metrics["final_position_error_m"] < 1e-9


def test_calibrated_wheels_undo_the_simulated_systematic_errors(tmp_path):
    rng = np.random.default_rng(1)
    rec = simulate(default_world(rng), RobotConfig(k_left=0.0, E_d=1.01, E_b=1.02), (), 30.0, rng)
    raw, _ = _run(rec, tmp_path, init="truth", odometry="wheels")
    fixed, _ = _run(rec, tmp_path, init="truth", odometry="wheels", calibrated=[1.01, 1.02])
    assert raw["final_position_error_m"] > 0.1 and fixed["final_position_error_m"] < 1e-9


def test_cli_run_writes_the_drift_metrics(data, tmp_path):
    from locmap.cli import main

    out = tmp_path / "cli"
    code = main(
        [
            "run",
            "dead-reckoning",
            "--dataset",
            "mrclam7",
            "--robot",
            "1",
            "--out",
            str(out),
            "--data-dir",
            str(data),
            "--set",
            "init=[0.5, 0.5, 0.1]",
        ]
    )
    assert code in (0, None)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["error_per_100m"] > 0
    assert (out / "errors.png").is_file()


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"init": "somewhere"}, "init"),
        ({"drive": "ackermann"}, "drive"),
        ({"calibrated": [1.0]}, "calibrated"),
    ],
)
def test_bad_settings_are_settings_errors(tmp_path, settings, message):
    rng = np.random.default_rng(0)
    rec = simulate(default_world(rng), RobotConfig(), (), 5.0, rng)
    with pytest.raises(SettingsError, match=message):
        _run(rec, tmp_path, **settings)
