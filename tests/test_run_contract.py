"""The run contract: every pipeline's run folder describes one estimate, and `locmap eval` on its two
trajectory files reproduces the ATE in metrics.json (short real-data excerpts)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import GRID_MAP_CASES
from locmap.cli import main
from locmap.data.datasets import load_recording
from locmap.data.formats.g2o import read_g2o
from locmap.data.formats.tum import read_tum
from locmap.evaluation.metrics import evaluate
from locmap.pipelines import runner
from locmap.pipelines.base import Result
from locmap.pipelines.registry import get

# pipeline, dataset, robot, excerpt start and duration [s], settings
CASES = [
    ("dead-reckoning", "mrclam7", 1, 10.0, 60.0, {}),
    ("dead-reckoning", "mrclam7", 1, 10.0, 60.0, {"init": "truth"}),
    ("ekf-localization", "mrclam7", 2, 0.0, 60.0, {}),
    ("ukf-localization", "mrclam7", 2, 0.0, 40.0, {}),
    ("pf-localization", "mrclam7", 2, 0.0, 40.0, {"particles": 300}),
    ("grid-localization", "mrclam7", 2, 0.0, 30.0, {}),
    ("ekf-slam", "mrclam7", 1, 0.0, 60.0, {}),
    ("fastslam", "mrclam7", 1, 0.0, 40.0, {"particles": 20}),
    ("graph-slam", "mrclam7", 1, 0.0, 60.0, {}),
    ("beacon-pose", "mrclam7", 2, 0.0, 60.0, {}),
    ("triangulation", "mrclam7", 2, 0.0, 60.0, {}),
    ("range-only", "plaza1", None, 0.0, 120.0, {}),
    ("trilateration", "plaza1", None, 0.0, 300.0, {}),
    ("gnss-wls", "android2021", None, 0.0, None, {}),
    ("gnss-ins", "planetary3", None, 0.0, 40.0, {"outages": [[20.0, 10.0]]}),
    ("strapdown", "planetary3", None, 0.0, 40.0, {"duration": 20.0}),
    ("gnss-wls", "android2023", None, 0.0, None, {}),
    ("gnss-spp", "rinex0759", None, 0.0, 600.0, {}),
    ("gnss-ekf", "rinex0759", None, 0.0, 600.0, {}),
    ("gnss-ekf", "android2023", None, 0.0, None, {}),
    ("laser-odometry", "intel-log", None, 0.0, 60.0, {}),
    ("place-recognition", "intel-log", None, 0.0, 60.0, {"min_gap": 10.0}),
    ("laser-slam", "intel-log", None, 0.0, 60.0, {"min_gap": 10.0}),
    ("occupancy-grid", "intel-log", None, 0.0, 300.0, {"resolution": 0.1}),
    *GRID_MAP_CASES,
]


def _recording(data, dataset, robot, start, duration):
    rec = load_recording(dataset, robot=robot, data_dir=data)
    if isinstance(rec, list):
        rec = rec[0]
    return rec.excerpt(start, duration)


@pytest.mark.parametrize("name, dataset, robot, start, duration, settings", CASES)
def test_eval_on_the_run_folder_reproduces_metrics(
    data, tmp_path, name, dataset, robot, start, duration, settings
):
    rec = _recording(data, dataset, robot, start, duration)
    out = tmp_path / "run"
    m = runner.run(get(name), rec, settings, out, dataset=dataset, report=False)
    assert m["ate_alignment"] in ("none", "origin", "se2", "se3", "sim3")
    stats, _ = evaluate("ape", out / "groundtruth.tum", out / "estimate.tum", align=m["ate_alignment"])
    assert stats["rmse"] == pytest.approx(m["ate_rmse_m"], abs=1e-6)
    assert stats["max"] == pytest.approx(m["ate_max_m"], abs=1e-6)
    assert stats["matched"] == m["matched"]
    assert 0.0 < m["coverage"] <= 1.0
    if m["ate_alignment"] != "none":
        assert "nees_mean" not in m
    # estimate.tum and estimate.npz hold the same poses
    npz = np.load(out / "estimate.npz")
    tum = read_tum(out / "estimate.tum")
    labels = tuple(npz["state_labels"])
    np.testing.assert_array_equal(tum.t, npz["t"])
    d = 2 if labels[2:3] != ("z",) else 3
    np.testing.assert_allclose(tum.xyz[:, :d], npz["mean"][:, :d], atol=1e-12)
    if labels[:3] == ("x", "y", "theta"):
        np.testing.assert_allclose(
            np.angle(np.exp(1j * (tum.planar[:, 2] - npz["mean"][:, 2]))), 0.0, atol=1e-9
        )
    # the recorded alignment transform maps the estimate onto the truth with that ATE
    T = np.asarray(m["T_truth_estimate"])
    truth = read_tum(out / "groundtruth.tum")
    moved = tum.xyz[np.isin(tum.t, truth.t)] @ T[:3, :3].T + T[:3, 3]
    assert np.sqrt(np.mean(np.sum((moved - truth.xyz) ** 2, axis=1))) == pytest.approx(
        m["ate_rmse_m"], abs=1e-6
    )


def test_slam_on_mrclam_is_scored_after_an_se2_alignment_without_nees(data, tmp_path):
    rec = _recording(data, "mrclam7", 1, 0.0, 120.0)
    for name in ("ekf-slam", "fastslam", "graph-slam"):
        settings = {"particles": 20} if name == "fastslam" else {}
        m = runner.run(get(name), rec, settings, tmp_path / name, dataset="mrclam7", report=False)
        assert m["ate_alignment"] == "se2" and m["frame"] == "slam"
        assert "nees_mean" not in m
        assert m["ate_rmse_m"] < 0.6 and m["landmark_rmse_m"] < 0.6
        assert len(m["T_truth_map"]) == 4
        assert (tmp_path / name / "landmarks.csv").read_text().startswith("id,x,y,var_x,cov_xy,var_y")


def test_gnss_writes_3d_enu_files_about_one_origin(data, tmp_path):
    rec = load_recording("android2021", data_dir=data)
    out = tmp_path / "gnss"
    m = runner.run(get("gnss-wls"), rec, {}, out, dataset="android2021", report=False)
    est, truth = read_tum(out / "estimate.tum"), read_tum(out / "groundtruth.tum")
    assert m["kind"] == "position3" and m["frame"] == "enu"
    lat, lon, h = rec.metadata["enu_origin"]
    assert m["origin"] == pytest.approx(
        {"lat_deg": np.rad2deg(lat), "lon_deg": np.rad2deg(lon), "height_m": h}
    )
    assert np.ptp(truth.xyz[:, 2]) > 0 or abs(truth.xyz[0, 2]) > 0  # true heights, not z = 0
    err = est.xyz - truth.xyz
    assert m["horizontal_rmse_m"] == pytest.approx(
        np.sqrt(np.mean(err[:, 0] ** 2 + err[:, 1] ** 2)), abs=1e-9
    )
    assert m["vertical_rmse_m"] == pytest.approx(np.sqrt(np.mean(err[:, 2] ** 2)), abs=1e-9)
    assert m["ate_rmse_m"] ** 2 == pytest.approx(m["horizontal_rmse_m"] ** 2 + m["vertical_rmse_m"] ** 2)
    assert m["horizontal_rmse_m"] < 5.0
    states = np.load(out / "states.npz")
    assert tuple(states["labels"]) == ("clock_bias",) and tuple(states["units"]) == ("m",)


def test_sphere2500_estimate_tum_equals_optimized_g2o(data, tmp_path):
    out = tmp_path / "sphere"
    code = main(
        [
            "run",
            "graph-slam",
            "--dataset",
            str(data / "posegraph" / "sphere2500.g2o"),
            "--out",
            str(out),
            "--no-report",
        ]
    )
    assert code == 0
    graph = read_g2o(out / "optimized.g2o")
    tum = read_tum(out / "estimate.tum")
    np.testing.assert_allclose(tum.xyz, graph.poses[:, :3], atol=1e-9)
    q_graph = graph.poses[:, 3:] * np.sign(np.sum(graph.poses[:, 3:] * tum.quat, axis=1))[:, None]
    np.testing.assert_allclose(tum.quat, q_graph, atol=1e-9)
    npz = np.load(out / "estimate.npz")
    assert npz["cov"].shape == (len(tum), 6, 6) and np.all(np.isnan(npz["cov"]))
    assert tuple(npz["cov_labels"]) == ("x", "y", "z", "rx", "ry", "rz")
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["solver"]["converged"] and metrics["kind"] == "pose3"


def test_a_non_finite_estimate_is_a_failed_run_that_leaves_the_folder(tmp_path):
    from locmap.data.recording import Recording, Stream
    from locmap.data.trajectory import Trajectory
    from locmap.errors import DivergenceError
    from locmap.pipelines.base import Pipeline

    t = np.linspace(0.0, 10.0, 11)
    truth = Trajectory.from_planar(t, np.column_stack([t, 0 * t, 0 * t]))
    rec = Recording(
        "line", {"velocity": Stream(t, {"v": np.ones_like(t), "omega": 0 * t})}, groundtruth=truth
    )

    def diverging(rec, settings, rng, progress):
        mean = rec.groundtruth.planar.copy()
        mean[-1, 0] = np.inf
        return Result(rec.groundtruth.t, mean, np.tile(np.eye(3), (len(mean), 1, 1)))

    out = tmp_path / "out"
    out.mkdir()
    (out / "metrics.json").write_text("{}")  # a previous run, which --force may replace
    (out / "keep.txt").write_text("old")
    with pytest.raises(DivergenceError, match="not finite"):
        runner.run(
            Pipeline("bad", "diverges", (), diverging), rec, {}, out, dataset="x", force=True, report=False
        )
    assert (out / "keep.txt").read_text() == "old"


def test_a_pipeline_file_may_not_take_a_contract_name():
    with pytest.raises(ValueError, match="collide"):
        Result(np.zeros(1), np.zeros((1, 3)), np.zeros((1, 3, 3)), files={"estimate.tum": b""})


def test_excerpt_is_seconds_from_the_start_and_checks_its_arguments(data):
    from locmap.errors import InputError

    rec = _recording(data, "mrclam7", 1, 0.0, None)
    part = rec.excerpt(100.0, 50.0)
    assert part.span[0] >= rec.span[0] + 100.0 and part.span[1] < rec.span[0] + 150.0
    for start, duration in ((-1.0, None), (0.0, 0.0), (1e6, None)):
        with pytest.raises(InputError):
            rec.excerpt(start, duration)


def test_point_cloud_maps_are_written_as_ply(tmp_path):
    from locmap.data.formats.ply import read_ply
    from locmap.data.recording import Recording
    from locmap.pipelines.base import Pipeline

    points = np.random.default_rng(0).normal(size=(50, 3))

    def mapping(rec, settings, rng, progress):
        t = np.arange(3.0)
        return Result(t, np.zeros((3, 3)), np.tile(np.eye(3), (3, 1, 1)), point_clouds={"map": points})

    runner.run(
        Pipeline("m", "maps", (), mapping), Recording("r", {}), {}, tmp_path / "o", dataset="x", report=False
    )
    np.testing.assert_array_equal(read_ply(tmp_path / "o" / "map.ply").xyz, points)
    with pytest.raises(ValueError, match="collide"):
        Result(
            np.zeros(1),
            np.zeros((1, 3)),
            np.zeros((1, 3, 3)),
            point_clouds={"map": points},
            files={"map.ply": b""},
        )
