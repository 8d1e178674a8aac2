"""Pipeline fastslam on a short MR.CLAM Dataset7 excerpt, through the runner and the CLI."""

from __future__ import annotations

import csv

import pytest

from locmap.cli import main
from locmap.data.datasets import load_recording
from locmap.errors import SettingsError
from locmap.pipelines import runner
from locmap.pipelines.fastslam import PIPELINE


@pytest.mark.parametrize("version", [1, 2])
def test_mrclam7_excerpt(data, tmp_path, version):
    rec = load_recording(data / "mrclam" / "MRCLAM_Dataset7", robot=1)
    rec = rec.between(rec.span[0], rec.span[0] + 90.0)
    out = tmp_path / f"fs{version}"
    settings = {"version": version, "particles": 30}
    m = runner.run(PIPELINE, rec, settings, out, dataset="mrclam7", report=False)
    assert m["ate_rmse_m"] < 0.5 and m["ate_alignment"] == "se2"
    assert m["landmark_rmse_m"] < 0.4
    assert m["counters"]["resamplings"] > 0
    rows = list(csv.DictReader(open(out / "landmarks.csv")))
    assert len(rows) == m["counters"]["landmarks"] >= 5
    assert {int(r["id"]) for r in rows} <= set(range(6, 21))


def test_cli_run_and_bad_settings(data, tmp_path):
    with pytest.raises(SettingsError, match="particles"):
        rec = load_recording(data / "mrclam" / "MRCLAM_Dataset7", robot=1)
        rec = rec.between(rec.span[0], rec.span[0] + 5.0)
        runner.run(PIPELINE, rec, {"particles": 0}, tmp_path / "bad", dataset="mrclam7", report=False)
    code = main(
        [
            "run",
            "fastslam",
            "--dataset",
            "mrclam7",
            "--robot",
            "1",
            "--set",
            "version=3",
            "--out",
            str(tmp_path / "cli"),
            "--no-report",
        ]
    )
    assert code == 2


def test_victoria_park_excerpt_prunes_spurious_landmarks(data, tmp_path):
    rec = load_recording(data / "victoria_park")
    rec = rec.between(rec.span[0], rec.span[0] + 60.0)
    m = runner.run(PIPELINE, rec, {"particles": 30}, tmp_path / "vp", dataset="vp", report=False)
    c = m["counters"]
    assert m["profile"]["association"] == "unknown"
    assert c["removed"] > 0.1 * c["new"]  # tentative trees that the laser then missed are dropped
    assert 20 < c["landmarks"] < c["new"]  # the map written holds the confirmed ones
    assert m["gnss_rmse_m"] < 3.5 and m["gnss_fixes_scored"] > 150
    rows = list(csv.DictReader(open(tmp_path / "vp" / "landmarks.csv")))
    assert len(rows) == c["landmarks"]
