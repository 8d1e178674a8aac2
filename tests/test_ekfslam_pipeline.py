"""Pipeline ekf-slam on short excerpts of MR.CLAM Dataset7 and Victoria Park, through the runner."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from locmap.data.datasets import load_recording
from locmap.errors import SettingsError
from locmap.pipelines import runner
from locmap.pipelines.ekf_slam import PIPELINE


def test_mrclam7_excerpt_maps_landmarks_by_barcode(data, tmp_path):
    rec = load_recording(data / "mrclam" / "MRCLAM_Dataset7", robot=1)
    t0 = rec.span[0]
    rec = rec.between(t0, t0 + 120.0)
    out = tmp_path / "run"
    m = runner.run(PIPELINE, rec, {}, out, dataset="mrclam7", report=False)
    assert m["settings"]["init"] == "origin" and m["profile"]["association"] == "known"
    assert m["counters"]["updates"] > 200
    # against Vicon after an SE(2) alignment, and the surveyed map after alignment
    assert m["ate_rmse_m"] < 0.35 and m["ate_alignment"] == "se2"
    assert m["landmark_rmse_m"] < 0.3
    with open(out / "landmarks.csv") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == ["id", "x", "y", "var_x", "cov_xy", "var_y"]
    ids = [int(r["id"]) for r in rows]
    assert len(ids) == len(set(ids)) == m["counters"]["landmarks"]
    assert set(ids) <= set(range(6, 21))
    assert all(float(r["var_x"]) > 0 and float(r["var_y"]) > 0 for r in rows)
    assert json.loads((out / "metrics.json").read_text())["landmark_rmse_m"] == m["landmark_rmse_m"]


def test_victoria_park_excerpt_unknown_association(data, tmp_path):
    rec = load_recording(data / "victoria_park")
    t0 = rec.span[0]
    rec = rec.between(t0, t0 + 60.0)
    m = runner.run(PIPELINE, rec, {}, tmp_path / "vp", dataset="victoria-park", report=False)
    jc = runner.run(PIPELINE, rec, {"method": "jcbb"}, tmp_path / "jc", dataset="vp", report=False)
    assert jc["counters"]["updates"] >= m["counters"]["updates"] - 5  # well separated trees: NN suffices
    c = m["counters"]
    assert m["profile"]["association"] == "unknown"
    assert c["updates"] > 15 * c["new"]  # trees are seen again and associated, not duplicated
    assert c["discarded"] < 0.05 * c["readings"]
    assert 20 < c["landmarks_confirmed"] < 80
    assert m["gnss_rmse_m"] < 3.5 and m["gnss_fixes_scored"] > 150


def test_known_association_on_detections_is_a_settings_error(data, tmp_path):
    rec = load_recording(data / "victoria_park")
    rec = rec.between(rec.span[0], rec.span[0] + 5.0)
    with pytest.raises(SettingsError, match="association"):
        runner.run(PIPELINE, rec, {"association": "known"}, tmp_path / "x", dataset="vp", report=False)
    with pytest.raises(SettingsError, match="range_std"):
        runner.run(PIPELINE, rec, {"range_std": -1}, tmp_path / "y", dataset="vp", report=False)
    with pytest.raises(SettingsError, match="method"):
        runner.run(PIPELINE, rec, {"method": "magic"}, tmp_path / "z", dataset="vp", report=False)


def test_simulated_run_with_truth_init_scores_in_the_data_frame(tmp_path):
    from locmap.data.sim import demo_scenario

    rec = demo_scenario(seed=2, duration=40.0)
    m = runner.run(PIPELINE, rec, {"init": "truth"}, tmp_path / "sim", dataset="sim", report=False)
    assert m["ate_rmse_m"] < 0.3 and m["landmark_rmse_m"] < 0.3
    assert np.isfinite(m["nees_mean"])


def test_loop_closures_are_peaks_of_the_position_sigma_that_collapse():
    from locmap.pipelines.ekf_slam import uncertainty_section

    t = np.arange(0.0, 400.0, 0.5)
    sigma = np.interp(t, [0, 100, 110, 200, 300, 330, 399], [0.1, 2.0, 0.3, 0.3, 1.0, 0.8, 0.9])
    cov = np.zeros((len(t), 3, 3))
    cov[:, 0, 0] = cov[:, 1, 1] = sigma**2 / 2
    n, closures, section = uncertainty_section(t, cov)
    assert n == 1  # the collapse at 100 s; the slow 20% dip after 300 s is no closure
    assert "1 peaks" in section.paragraphs[0]
    (c,) = closures
    assert c["t_s"] == 100.0 and c["fall_t_s"] == 106.0  # sigma 2.0 -> 0.3 over 10 s is below 1.0 at 105.9 s
    assert c["sigma_peak_m"] == pytest.approx(2.0) and c["sigma_after_m"] == pytest.approx(0.3)
    assert section.tables[0][1][:2] == ["100", "106"]


def test_mrclam1_excerpt_scores_the_map_without_robot_truth(data, tmp_path):
    """Dataset1 has no robot truth: the map alone is scored and drawn aligned to the surveyed landmarks."""
    rec = load_recording(data / "mrclam" / "MRCLAM_Dataset1", robot=1)
    assert rec.groundtruth is None
    rec = rec.between(rec.span[0], rec.span[0] + 150.0)
    out = tmp_path / "d1"
    m = runner.run(PIPELINE, rec, {}, out, dataset="mrclam1")
    assert "ate_rmse_m" not in m and m["landmarks_scored"] >= 8
    errors = m["landmark_errors_m"]
    assert len(errors) == m["landmarks_scored"]
    assert m["landmark_rmse_m"] == pytest.approx(np.sqrt(np.mean(np.square(list(errors.values())))), abs=1e-4)
    # 11 and 17 are exchanged in Dataset1's survey (evidence/slam.py); the rest is mapped to centimetres
    assert all(e < 0.3 for k, e in errors.items() if k not in ("11", "17"))
    assert (out / "trajectory.png").stat().st_size > 0
    assert "surveyed landmarks" in (out / "report.html").read_text()
