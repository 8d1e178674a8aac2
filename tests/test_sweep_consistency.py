"""The Monte Carlo NEES study of a simulator sweep: each run's NEES from its folder agrees with the runner's
scoring, and the band is chi2(N n) / N."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from scipy.stats import chi2

from locmap.cli import main
from locmap.data.formats.tum import format_tum
from locmap.data.trajectory import Trajectory
from locmap.errors import SettingsError
from locmap.pipelines import sweep
from locmap.pipelines.sweep_consistency import run_nees, study

SETTINGS = ["calibrate=false", "range_std=0.1", "bearing_std=0.0349066", "init=truth", "lag=0"]


@pytest.fixture(scope="module")
def sim_runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("mc") / "out"
    sets = [a for s in SETTINGS for a in ("--set", s)]
    argv = ["sweep", "ekf-localization", "--dataset", "sim", "--duration", "15", "--seeds", "0-2", *sets]
    assert main([*argv, "--out", str(out), "--threads", "--workers", "1", "--consistency"]) == 0
    with open(out / "sweep.csv") as f:
        rows = list(csv.DictReader(f))
    folders = [out / sweep.Task("sim", None, int(r["seed"])).folder for r in rows]
    return out, rows, folders


def test_run_nees_matches_the_runner(sim_runs):
    _, rows, folders = sim_runs
    for r, folder in zip(rows, folders, strict=True):
        t, nees = run_nees(folder)
        assert len(t) == int(r["steps"])
        assert np.mean(nees) == pytest.approx(float(r["nees_mean"]), rel=1e-9)


def test_study_band_and_fraction(sim_runs):
    out, _, folders = sim_runs
    s = study(folders)
    per_run = np.array([run_nees(f)[1] for f in folders])  # one clock: every run has every step
    assert np.allclose(s.nees, per_run.mean(axis=0))
    lo, hi = chi2.ppf([0.025, 0.975], 3 * 3) / 3
    assert (s.lower, s.upper) == pytest.approx((lo, hi))
    assert s.fraction_inside == pytest.approx(np.mean((s.nees >= lo) & (s.nees <= hi)))
    written = json.loads((out / "consistency.json").read_text())
    assert written["runs"] == 3 and written["steps"] == len(s.t) == per_run.shape[1]
    assert (out / "consistency.png").stat().st_size > 1000
    with pytest.raises(SettingsError, match="at least 2 runs"):
        study(folders[:1])


def _run_folder(folder, t, errors, var):
    """A run folder of planar estimates ``errors`` (K, 3) off a truth at the origin, covariance var * I."""
    folder.mkdir()
    truth = Trajectory.from_planar(np.unique(t), np.zeros((len(np.unique(t)), 3)))
    (folder / "groundtruth.tum").write_text(format_tum(truth))
    cov = np.repeat(var * np.eye(3)[None], len(t), axis=0)
    np.savez(folder / "estimate.npz", t=t, mean=errors, cov=cov, kind="pose2", alignment="none")
    return folder


def test_a_repeated_epoch_counts_once_with_its_last_estimate(tmp_path):
    """An epoch recorded twice (prediction, then the update) is one step of the study, its NEES the
    posterior's: e^T P^-1 e of the last row, here 0.5^2 * 3 / 0.25 = 3, against 12 for the prior row."""
    t = np.array([0.0, 0.1, 0.1, 0.2])
    errors = np.array([[0.5] * 3, [1.0] * 3, [0.5] * 3, [0.5] * 3])
    folders = [_run_folder(tmp_path / f"r{i}", t, errors, 0.25) for i in range(2)]
    s = study(folders)
    np.testing.assert_allclose(s.t, [0.0, 0.1, 0.2])
    np.testing.assert_allclose(s.nees, [3.0, 3.0, 3.0])
