"""Range-only localization: Jacobians against central differences, the likelihood against scipy, the window
fix on exact synthetic data, and both filters on a Plaza1 excerpt against the ground truth."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import norm

from locmap.data.datasets import load_recording
from locmap.errors import GeometryError, SettingsError
from locmap.estimation.jacobians import check_jacobians
from locmap.localization.range_only import (
    CalibratedRange,
    CalibratedRangeDrive,
    range_log_likelihood,
    window_fix,
)
from locmap.models.motion import Unicycle
from locmap.pipelines import runner
from locmap.pipelines.range_only import PIPELINE


def test_jacobians_match_central_differences():
    x = np.array([3.0, -2.0, 0.7, 1.05, 0.3])
    assert check_jacobians(CalibratedRange((10.0, 4.0)), x).passed
    assert check_jacobians(CalibratedRangeDrive(), x, np.array([0.8, 0.1])).passed


def test_range_log_likelihood_matches_scipy_and_the_outlier_mixture():
    rng = np.random.default_rng(0)
    states = np.column_stack([rng.uniform(-5, 5, (40, 3)), rng.uniform(0.9, 1.1, 40), rng.uniform(-1, 1, 40)])
    b = rng.uniform(-20, 20, (3, 2))
    r = rng.uniform(5, 30, 3)
    got = range_log_likelihood(states, b, r, 0.5)
    d = np.linalg.norm(states[:, None, :2] - b, axis=2)
    want = norm.logpdf(r, states[:, 3:4] * d + states[:, 4:5], 0.5).sum(axis=1)
    np.testing.assert_allclose(got, want, rtol=1e-12)
    mixed = range_log_likelihood(states[:1], b[:1], r[:1], 0.5, 0.1, 0.01)
    n = norm.pdf(r[0], states[0, 3] * d[0, 0] + states[0, 4], 0.5)
    assert mixed[0] == pytest.approx(math.log(0.9 * n + 0.1 * 0.01))


def test_window_fix_recovers_pose_and_scale_from_exact_ranges():
    rng = np.random.default_rng(1)
    u = Unicycle()
    path = [np.zeros(3)]
    for _ in range(59):
        path.append(u.f(path[-1], [1.0, 0.05]))
    path = np.array(path)
    T = np.array([4.0, -7.0, 2.2])
    c, s = math.cos(T[2]), math.sin(T[2])
    world = T[:2] + path[:, :2] @ np.array([[c, s], [-s, c]])
    beacons = np.array([[-30.0, 10.0], [20.0, -15.0], [25.0, 30.0], [-10.0, 50.0]])[rng.integers(0, 4, 60)]
    ranges = 1.06 * np.linalg.norm(world - beacons, axis=1)
    fix = window_fix(path, ranges, beacons, 0.5)
    np.testing.assert_allclose(fix.x, [*T, 1.06], atol=1e-6)
    assert fix.rms < 1e-6
    with pytest.raises(GeometryError, match="3 distinct beacons"):
        window_fix(path[:5], ranges[:5], np.repeat(beacons[:1], 5, axis=0), 0.5)


@pytest.mark.parametrize("filt", ["ekf", "pf"])
def test_plaza1_excerpt_from_the_data_with_online_calibration(data, tmp_path, filt):
    rec = load_recording("plaza1", data_dir=data)
    t0 = rec.span[0]
    excerpt = rec.between(t0, t0 + 300.0)
    m = runner.run(
        PIPELINE,
        excerpt,
        {"filter": filt, "particles": 2000},
        tmp_path / filt,
        dataset="plaza1",
        report=False,
    )
    assert m["ate_rmse_m"] < 0.6
    assert 1.0 < m["nees_mean"] < 6.0
    # the ranges read long: a regression of the ranges on the true distances gives a scale of 1.069
    assert 1.04 < m["final_scale"] < 1.10


def test_settings_errors(data):
    rec = load_recording("plaza1", data_dir=data)
    with pytest.raises(SettingsError, match="filter"):
        PIPELINE.run(rec, PIPELINE.resolve({"filter": "ukf"}), np.random.default_rng(0), lambda it, **k: it)
    with pytest.raises(SettingsError, match="uniform"):
        PIPELINE.run(rec, PIPELINE.resolve({"init": "uniform"}), np.random.default_rng(0), lambda it, **k: it)
