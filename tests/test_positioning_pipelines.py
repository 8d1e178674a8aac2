"""Pipelines trilateration (Plaza1), beacon-pose and triangulation (MR.CLAM 7) on short real excerpts."""

from __future__ import annotations

import json

import numpy as np

from locmap.data.datasets import load_recording
from locmap.pipelines import runner
from locmap.pipelines.registry import get


def _run(name, rec, tmp_path, **settings):
    out = tmp_path / name
    metrics = runner.run(get(name), rec, settings, out, dataset="excerpt", report=False)
    return metrics, out


def test_trilateration_on_plaza1_excerpt_calibrates_the_range_scale(data, tmp_path):
    rec = load_recording("plaza1", data_dir=data)
    rec = rec.between(rec.span[0], rec.span[0] + 240.0)
    m, out = _run("trilateration", rec, tmp_path)
    # the range scale against the ground truth, by regression of measured on true ranges
    b = rec["beacons"]
    inside = rec.groundtruth.covers(b.t)
    pos = rec.groundtruth.interpolate(b.t[inside]).planar[:, :2]
    true = np.linalg.norm(pos - rec.beacons.xy[rec.beacons.index(b["id"][inside])], axis=1)
    scale, offset = np.linalg.lstsq(np.column_stack([true, np.ones_like(true)]), b["range"][inside])[0]
    assert abs(m["range_scale"] - scale) < 0.02
    assert abs(m["range_scale"] - 1.0) > 0.04  # the ranges' systematic error is several percent
    assert m["ate_rmse_m"] < 1.0 and m["fraction_epochs_solved"] > 0.8
    assert 0.5 < m["nees_mean"] < 4.0  # (x, y): 2 when consistent
    assert len(np.loadtxt(out / "estimate.tum")) == m["counters"]["epochs_solved"] == m["steps"]
    uncalibrated, _ = _run("trilateration", rec, tmp_path / "none", range_model="none")
    assert uncalibrated["ate_rmse_m"] > 2 * m["ate_rmse_m"]


def test_beacon_pose_and_triangulation_on_mrclam7_excerpt(data, tmp_path):
    rec = load_recording("mrclam7", robot=1, data_dir=data)
    rec = rec.between(rec.span[0] + 30.0, rec.span[0] + 330.0)
    m, out = _run("beacon-pose", rec, tmp_path)
    assert m["ate_rmse_m"] < 0.6 and m["heading_rmse_rad"] < 0.2
    assert 1.0 < m["nees_mean"] < 8.0  # (x, y, theta): 3 when consistent
    assert 0.2 < m["fraction_epochs_solved"] <= 1.0
    assert m["counters"]["too_uncertain"] > 0  # two landmarks at nearly one bearing are refused
    est = np.load(out / "estimate.npz")
    assert est["mean"].shape == (m["steps"], 3) and list(est["state_labels"]) == ["x", "y", "theta"]
    t, _ = _run("triangulation", rec, tmp_path)
    assert t["counters"]["epochs_solved"] > 0 and t["ate_rmse_m"] < 0.5
    saved = json.loads((tmp_path / "triangulation" / "metrics.json").read_text())
    assert saved["counters"]["epochs_with_enough_landmarks"] >= saved["counters"]["epochs_solved"]
