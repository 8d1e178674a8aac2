"""Noise tuning over a simulator sweep: the NIS match picks the range noise the simulator used."""

from __future__ import annotations

import json

import pytest
from scipy.stats import chi2

from locmap.cli import main
from locmap.errors import SettingsError
from locmap.pipelines.sweep_tuning import nis_tuning


def test_nis_tuning_finds_the_simulated_noise(tmp_path):
    # the simulator's range-bearing noise is std (0.1 m, 2 deg); the EKF is told the bearing's
    out = tmp_path / "tune"
    sets = ["calibrate=false", "init=truth", "lag=0", "bearing_std=0.0349066"]
    argv = ["sweep", "ekf-localization", "--dataset", "sim", "--duration", "20", "--seeds", "0"]
    argv += [a for s in sets for a in ("--set", s)] + ["--grid", "range_std=[0.03,0.1,0.3]"]
    assert main([*argv, "--out", str(out), "--threads", "--workers", "1", "--tune-nis", "2"]) == 0
    scored = json.loads((out / "tuning.json").read_text())
    assert scored[0]["settings"] == {"range_std": 0.1}
    assert scored[0]["expected"] == pytest.approx(chi2.ppf(0.5, 2)) == pytest.approx(2 * 0.6931471805599453)
    # too small a noise: NIS above its expectation; too large: below
    by = {s["settings"]["range_std"]: s["nis_median"] for s in scored}
    assert by[0.03] > scored[0]["expected"] > by[0.3]


def test_nis_tuning_needs_nis():
    with pytest.raises(SettingsError, match="no run of the sweep reports nis_median"):
        nis_tuning([{"status": "ok", "gate": 0.9}], ["gate"])
