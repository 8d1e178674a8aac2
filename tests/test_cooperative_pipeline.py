"""cooperative-localization: the joint filter's models, its agreement with the single-robot EKF, and the
robots' readings of each other on a minute of all five MR.CLAM Dataset7 robots."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import platform_settings
from locmap.data.datasets import load_recording
from locmap.errors import SettingsError
from locmap.estimation.jacobians import check_jacobians
from locmap.localization.calibration import N_COMMAND
from locmap.localization.cooperative import PointReading, RobotReading
from locmap.pipelines import cooperative, ekf_localization, runner
from locmap.pipelines.runner import score_result


def _quiet(iterable, total=None, desc=""):
    return iterable


@pytest.fixture(scope="module")
def minute(data):
    """A minute of all five robots, 100 s into the run (one shared clock)."""
    recs = load_recording("mrclam7", data_dir=data)
    t0 = max(rec.span[0] for rec in recs) + 100.0
    return [rec.between(t0, t0 + 60.0) for rec in recs]


@pytest.fixture(scope="module")
def joint(minute):
    """The joint filter without and with the robots' readings of each other, and without them started at
    the true poses."""
    out = {}
    for key, given in (("alone", {"use_robots": False}), ("truth", {"use_robots": False, "init": "truth"})):
        out[key] = cooperative.run(minute, platform_settings(cooperative.PIPELINE, given), None, _quiet)
    out["joint"] = cooperative.run(minute, platform_settings(cooperative.PIPELINE, {}), None, _quiet)
    return out


def test_robot_reading_jacobian_matches_finite_differences():
    rng = np.random.default_rng(0)
    xs = rng.normal(size=N_COMMAND + 2)
    xs[-2:] += [3.0, -1.0]  # robot j a few metres away
    assert check_jacobians(RobotReading(N_COMMAND), xs).passed
    assert check_jacobians(PointReading(np.array([3.0, -1.0])), xs[:3]).passed


def test_without_robot_readings_the_blocks_are_independent_filters(minute, joint):
    """Blocks that never interact give each robot what the filter over that robot alone gives."""
    settings = platform_settings(cooperative.PIPELINE, {"use_robots": False, "init": "truth"})
    for rec, res in zip(minute[::2], joint["truth"][::2], strict=True):
        (alone,) = cooperative.run([rec], settings, None, _quiet)
        common, a, b = np.intersect1d(res.t, alone.t, return_indices=True)
        assert len(common) > 0.9 * len(alone.t)
        np.testing.assert_allclose(res.mean[a], alone.mean[b], atol=1e-9)
        np.testing.assert_allclose(res.cov[a], alone.cov[b], atol=1e-12)
        assert res.counters == alone.counters


def test_without_robot_readings_the_blocks_track_the_single_robot_ekf(minute, joint):
    """Each block is the single-robot filter's state and models: against ekf-localization (default
    settings, both started at the true pose) the RMSE per robot agrees within 5 cm (the held commands are
    integrated over other intervals, and ekf-localization adds its own relocalization)."""
    # the joint filter's blocks hold the lag fixed and the bearing bias constant: the single filter too
    fixed = {"init": "truth", "lag_std": 0.0, "bearing_bias_tau": 0.0}
    settings = platform_settings(ekf_localization.PIPELINE, fixed)
    for rec, res in zip(minute, joint["truth"], strict=True):
        single = ekf_localization.PIPELINE.run(rec, settings, np.random.default_rng(0), _quiet)
        ours, theirs = (score_result(r, rec.groundtruth).metrics["ate_rmse_m"] for r in (res, single))
        assert ours == pytest.approx(theirs, abs=0.05)
        assert res.counters["used"] == pytest.approx(single.counters["used"], rel=0.05)
        assert res.counters["robot_used"] == 0


def test_robot_readings_improve_the_mean_position_error_against_vicon(minute, joint):
    """Both start from their own first fixes; the readings of one another lower the mean RMSE by 10% (0.26
    to 0.17 m here: robot 2 0.41 to 0.14 m, robot 5 0.53 to 0.33 m) and cost no robot more than 5 cm
    (robot 4: 0.065 to 0.10 m)."""
    err = {
        key: [
            score_result(r, rec.groundtruth).metrics["ate_rmse_m"]
            for r, rec in zip(joint[key], minute, strict=True)
        ]
        for key in ("alone", "joint")
    }
    used = sum(r.counters["robot_used"] for r in joint["joint"])
    gated = sum(r.counters["robot_gated_out"] for r in joint["joint"])
    assert used > 100 and gated < used
    assert np.mean(err["joint"]) < 0.9 * np.mean(err["alone"])
    assert all(c < a + 0.05 for c, a in zip(err["joint"], err["alone"], strict=True))
    assert max(err["joint"]) < 0.4


def test_runner_writes_one_folder_per_robot_and_the_joint_metrics(minute, tmp_path):
    short = [rec.between(rec.span[0], rec.span[0] + 30.0) for rec in minute]
    metrics = runner.run(cooperative.PIPELINE, short, {}, tmp_path / "out", dataset="mrclam7", report=False)
    top = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert top["robot"] == "all" and sorted(top["robots"]) == [f"robot{n}" for n in range(1, 6)]
    assert metrics["mean"]["ate_rmse_m"] == pytest.approx(
        np.mean([m["ate_rmse_m"] for m in top["robots"].values()])
    )
    for n in range(1, 6):
        folder = tmp_path / "out" / f"robot{n}"
        assert (folder / "estimate.tum").is_file() and (folder / "groundtruth.tum").is_file()
        t = np.load(folder / "estimate.npz")["t"]
        assert np.all(np.diff(t) > 0) and np.max(np.diff(t)) <= 0.1 + 1e-6


def test_user_mistakes_are_settings_errors(minute, tmp_path):
    with pytest.raises(SettingsError, match="--robot all"):
        runner.run(cooperative.PIPELINE, minute[0], {}, tmp_path / "one", dataset="mrclam7", report=False)
    with pytest.raises(SettingsError, match="use_robots"):
        cooperative.run(minute, cooperative.PIPELINE.resolve({"use_robots": "yes"}), None, _quiet)
    with pytest.raises(SettingsError, match="robot"):
        cooperative.run([minute[0], minute[0]], cooperative.PIPELINE.resolve({}), None, _quiet)
