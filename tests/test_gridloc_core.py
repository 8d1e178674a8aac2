"""Grid localization: the slice-wise motion against the unicycle's closed form, and the pipeline's global
localization on a MR.CLAM excerpt against the Vicon truth."""

from __future__ import annotations

import math

import numpy as np
import pytest

from locmap.data.datasets import load_recording
from locmap.errors import InputError
from locmap.estimation.histogram import HistogramFilter
from locmap.geometry.angles import wrap
from locmap.localization.grid import cell_poses, pose_grid, predict_motion
from locmap.pipelines import runner
from locmap.pipelines.grid_localization import PIPELINE


def test_motion_moves_each_heading_slice_along_its_heading():
    grid = pose_grid((0.0, 4.0, 0.0, 4.0), 0.1, 8)
    belief = np.zeros(grid.shape)
    belief[20, 20, :] = 1.0  # one cell, every heading
    hf = predict_motion(HistogramFilter(grid, belief), 1.0, math.pi / 4, 0.0, 0.0)
    start = grid.centers(0)[20], grid.centers(1)[20]
    for k, theta in enumerate(grid.centers(2)):
        # the slice of heading theta lands, turned by pi / 4 (one heading cell), ds along theta
        src = hf.belief[:, :, (k + 1) % 8]
        assert src.sum() == pytest.approx(1.0 / 8)
        mean = np.array([src.sum(axis=1) @ grid.centers(0), src.sum(axis=0) @ grid.centers(1)]) / src.sum()
        np.testing.assert_allclose(mean, [start[0] + math.cos(theta), start[1] + math.sin(theta)], atol=1e-9)
    assert hf.belief.sum() == pytest.approx(1.0)
    assert cell_poses(grid).shape == (int(np.prod(grid.shape)), 3)
    with pytest.raises(InputError, match="extent"):
        pose_grid((1.0, 0.0, 0.0, 1.0), 0.1, 8)


def test_global_grid_localization_on_a_mrclam_excerpt(data, tmp_path):
    rec = load_recording(data / "mrclam" / "MRCLAM_Dataset7", robot=2)
    t0 = rec.span[0]
    excerpt = rec.between(t0 + 100.0, t0 + 160.0)
    m = runner.run(PIPELINE, excerpt, {}, tmp_path / "grid", dataset="mrclam7", report=False)
    npz = np.load(tmp_path / "grid" / "estimate.npz")
    late = (npz["t"] > t0 + 130.0) & (npz["t"] <= excerpt.groundtruth.t[-1])
    truth = excerpt.groundtruth.interpolate(npz["t"][late]).planar
    err = np.hypot(*(npz["mean"][late, :2] - truth[:, :2]).T)
    assert np.sqrt(np.mean(err**2)) < 0.2  # from a uniform belief over the arena (0.12 m; 15 deg cells: 0.32)
    assert m["counters"]["updates"] > 100
    # not overconfident: the pose NEES stays below its chi-square(3) mean (0.4 here; 15 deg cells, white
    # independent readings and the raw ranges: 3.8)
    e = np.column_stack([npz["mean"][late, :2] - truth[:, :2], wrap(npz["mean"][late, 2] - truth[:, 2])])
    nees = np.einsum("ni,ni->n", e, np.linalg.solve(npz["cov"][late], e[..., None])[..., 0])
    assert np.mean(nees) < 3.0
