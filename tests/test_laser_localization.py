"""Laser localization on a grid map: the odometry motion model, the free-space prior, correlative matching
against an exhaustive search, and MCL on a short excerpt of intel's second half."""

from __future__ import annotations

import math

import numpy as np
import pytest

from locmap.data.datasets import load_recording
from locmap.geometry import se2
from locmap.localization.laser_mcl import FreeSpace, sample_odometry
from locmap.localization.scan_matching import correlative_match
from locmap.mapping.occupancy import OccupancyGrid, integrate_scans
from locmap.mapping.occupancy_fields import LikelihoodField
from locmap.pipelines.laser_maps import build_grid, scan_arrays
from locmap.pipelines.laser_mcl import PIPELINE, laser_filter, split_scans
from locmap.pipelines.laser_odometry import odometry_increments


def test_sample_odometry_is_unbiased_and_noise_free_without_alphas():
    rng = np.random.default_rng(0)
    x = np.tile([1.0, 2.0, 0.3], (20000, 1))
    for u in ([0.5, 0.1, 0.2], [-0.3, 0.05, -0.1]):
        exact = sample_odometry(x[:3], u, (0, 0, 0, 0), rng)
        np.testing.assert_allclose(exact, np.tile(se2.compose(x[0], u), (3, 1)), atol=1e-12)
        noisy = sample_odometry(x, u, (0.01, 0.001, 0.01, 0.001), rng)
        assert np.allclose(noisy[:, :2].mean(axis=0), se2.compose(x[0], u)[:2], atol=3e-3)
        assert 0.0 < noisy[:, 0].std() < 0.1


def test_free_space_draws_only_free_cells():
    l = np.full((20, 30), 2.0)
    l[5:10, 3:20] = -2.0
    grid = OccupancyGrid(l, 0.1, [1.0, -1.0])
    poses = FreeSpace(grid)(5000, np.random.default_rng(1))
    assert np.all(grid.free()[tuple(grid.world_to_cell(poses[:, :2]).T)])
    assert FreeSpace(grid).area == pytest.approx(5 * 17 * 0.01)
    assert np.ptp(poses[:, 2]) > 6.0


def _room():
    """A 6 x 4 m room with a pillar, mapped from three poses, and a scan from a fourth."""
    angles = np.linspace(-math.pi, math.pi, 360, endpoint=False)

    def scan(pose):
        d = np.column_stack([np.cos(pose[2] + angles), np.sin(pose[2] + angles)])
        t = np.full(len(angles), np.inf)
        for axis, lo, hi in ((0, 0.0, 6.0), (1, 0.0, 4.0)):
            with np.errstate(divide="ignore"):
                for wall in (lo, hi):
                    s = (wall - pose[axis]) / d[:, axis]
                    t = np.where(s > 0, np.minimum(t, s), t)
        c = np.array([3.5, 2.5]) - pose[:2]  # a pillar of radius 0.3 m
        b = d @ c
        disc = b**2 - (c @ c - 0.09)
        hit = np.where(disc > 0, b - np.sqrt(np.maximum(disc, 0)), np.inf)
        return np.minimum(t, np.where(hit > 0, hit, np.inf))

    poses = np.array([[1.0, 1.0, 0.0], [4.5, 1.2, 1.0], [2.0, 3.0, -2.0]])
    grid = integrate_scans(
        None, poses, np.array([scan(p) for p in poses]), angles, max_range=10.0, resolution=0.05
    )
    return grid, scan, angles


def test_correlative_match_equals_the_exhaustive_search():
    grid, scan, angles = _room()
    field = LikelihoodField.from_grid(grid, sigma=0.05, max_range=10.0)
    true = np.array([2.43, 1.71, 0.37])
    r = scan(true)
    pts = np.column_stack([r * np.cos(angles), r * np.sin(angles)])[np.isfinite(r)]
    guess = true + [0.12, -0.09, 0.05]
    m = correlative_match(field, pts, guess, window=(0.2, 0.2, 0.1))
    # exhaustive: every translation in cell steps and heading in the same steps as the search
    step = 0.05 / np.max(np.hypot(*pts.T))
    ths = guess[2] + step * np.arange(-math.ceil(0.1 / step), math.ceil(0.1 / step) + 1)
    off = 0.05 * np.arange(-4, 5)
    X, Y, T = np.meshgrid(guess[0] + off, guess[1] + off, ths, indexing="ij")
    cand = np.column_stack([X.ravel(), Y.ravel(), T.ravel()])
    full = np.array([field.lookup(se2.transform_points(c, pts)).sum() for c in cand])
    assert m.score == pytest.approx(full.max(), abs=1e-9)
    assert m.evaluated < len(cand)  # the bound pruned part of the window
    assert np.hypot(*(m.pose[:2] - true[:2])) < 0.04 and abs(m.pose[2] - true[2]) < 0.02
    assert np.all(np.linalg.eigvalsh(m.cov) > 0)


@pytest.fixture(scope="module")
def intel(data):
    rec = load_recording("intel-log", data_dir=data)
    t, ranges, angles = scan_arrays(rec)
    return rec, t, ranges, angles, odometry_increments(rec, {})


def test_mcl_tracks_an_intel_excerpt_from_a_global_start(intel):
    """Map from the first half, a global start on 30 scans (about 80 s) of the second half: the estimate
    is within 0.25 m of the corrected pose within 30 s of data, and mostly stays so (a poorly mapped stretch
    of this excerpt costs it about 1 m for three scans)."""
    rec, t, ranges, angles, inc = intel
    settings = PIPELINE.resolve({"particles": 20000, "n_min": 1000, "resolution": 0.1, "sigma": 0.1})
    mapped, local = split_scans(t, settings)
    truth = rec.groundtruth.interpolate(t).planar
    grid = build_grid(truth[mapped], ranges[mapped], angles, settings)
    filt = laser_filter(grid, settings)
    rng = np.random.default_rng(0)
    belief, errors = filt.start(int(settings["particles"]), rng), []
    for n, k in enumerate(local[:30]):
        belief, info = filt.step(belief, np.zeros(3) if n == 0 else inc[k], ranges[k], angles, rng)
        errors.append(np.hypot(*(belief.pose()[0][:2] - truth[k, :2])))
    errors = np.array(errors)
    settled = t[local[:30]] - t[local[0]] > 30.0
    assert errors[0] > 1.0  # a global start: the first estimate is nowhere
    assert np.any(errors[~settled] < 0.25)
    assert np.median(errors[settled]) < 0.08
    assert np.mean(errors[settled] < 0.25) > 0.8
