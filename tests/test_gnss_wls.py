"""Pipeline gnss-wls on the Android 2021 log: output contract, accuracy against the ground truth, and one
epoch's fix against scipy's least squares."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.optimize import least_squares

from locmap.cli import main
from locmap.data.datasets import load_recording
from locmap.geometry.wgs84 import ecef_to_enu, geodetic_to_ecef
from locmap.pipelines import runner
from locmap.pipelines.registry import get
from locmap.positioning.multilateration import multilaterate


def test_gnss_wls_pipeline_outputs_and_accuracy(data, tmp_path):
    out = tmp_path / "run"
    assert (
        main(["run", "gnss-wls", "--dataset", "android2021", "--data-dir", str(data), "--out", str(out)]) == 0
    )
    m = json.loads((out / "metrics.json").read_text())
    plain = tmp_path / "plain"
    args = ["--dataset", "android2021", "--data-dir", str(data), "--out", str(plain), "--set", "loss=none"]
    assert main(["run", "gnss-wls", *args]) == 0
    wls = json.loads((plain / "metrics.json").read_text())
    # the robust default against plain weighted least squares on the same epochs
    assert m["horizontal_rmse_m"] < 0.95 * wls["horizontal_rmse_m"]
    assert m["horizontal_p95_m"] < wls["horizontal_p95_m"]
    assert m["counters"]["epochs_solved"] == 7
    # the reported uncertainties are optimistic: the residuals' robust spread exceeds them
    epochs = np.loadtxt(out / "epochs.csv", delimiter=",", skiprows=1)
    assert np.all(epochs[:, 8] >= 1.0) and m["sigma_scale_mean"] > 1.2
    lines = (out / "estimate.csv").read_text().splitlines()
    assert lines[0] == "t,x_ecef,y_ecef,z_ecef,lat_deg,lon_deg,height_m" and len(lines) == 8
    v = np.array([[float(c) for c in line.split(",")] for line in lines[1:]])
    back = geodetic_to_ecef(np.deg2rad(v[:, 4]), np.deg2rad(v[:, 5]), v[:, 6])
    np.testing.assert_allclose(back, v[:, 1:4], atol=1e-3)
    rec = load_recording("android2021", data_dir=data)
    tum = np.loadtxt(out / "estimate.tum")
    np.testing.assert_allclose(tum[:, 0], v[:, 0])
    np.testing.assert_allclose(tum[:, 1:4], ecef_to_enu(v[:, 1:4], *rec.metadata["enu_origin"]), atol=1e-3)
    truth = rec.groundtruth.interpolate(tum[:, 0]).xyz
    h = np.hypot(*(tum[:, 1:3] - truth[:, :2]).T)
    assert np.sqrt(np.mean(h**2)) == pytest.approx(m["horizontal_rmse_m"], rel=1e-6)


def test_default_beats_gnss_lib_py_on_its_epochs(data, tmp_path):
    # gnss_lib_py's weighted least squares reaches about 1.7 m horizontal RMSE on this log without its
    # first epoch (its own plain weighted least squares gives the same there, checked below)
    rec = load_recording("android2021", data_dir=data)
    six = rec.between(rec["pseudoranges"].t[1], rec.span[1] + 1.0)
    pipe = get("gnss-wls")
    m = runner.run(pipe, six, {}, tmp_path / "robust", dataset="android2021", report=False)
    wls = runner.run(pipe, six, {"loss": "none"}, tmp_path / "wls", dataset="android2021", report=False)
    assert m["counters"]["epochs_solved"] == 6
    assert wls["horizontal_rmse_m"] == pytest.approx(1.7, abs=0.1)
    assert m["horizontal_rmse_m"] < 1.7


def test_one_epoch_matches_scipy_weighted_least_squares(data):
    row = load_recording("android2021", data_dir=data)["pseudoranges"].row(3)
    s, rho, sig = row["sat_xyz"], row["pseudorange"], row["sigma"]
    fix = multilaterate(s, rho, sig)
    ref = least_squares(
        lambda x: (rho - np.linalg.norm(s - x[:3], axis=1) - x[3]) / sig,
        np.zeros(4),
        xtol=1e-15,
        ftol=1e-15,
        gtol=1e-15,
    )
    np.testing.assert_allclose(fix.x, ref.x, atol=1e-4)
    J = ref.jac
    np.testing.assert_allclose(fix.cov, np.linalg.inv(J.T @ J), rtol=1e-6, atol=1e-9)
