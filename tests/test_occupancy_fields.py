"""The distance and likelihood fields of a grid against brute force."""

from __future__ import annotations

import numpy as np
import pytest

from locmap.errors import InputError
from locmap.mapping.occupancy import OccupancyGrid
from locmap.mapping.occupancy_fields import LikelihoodField, distance_field


def _random_grid(seed=0, shape=(40, 55), res=0.1):
    rng = np.random.default_rng(seed)
    l = np.where(rng.random(shape) < 0.03, 2.0, -1.0)
    return OccupancyGrid(l, res, np.array([-1.3, 0.7]))


def _brute_distance(grid, xy):
    centres = grid.cell_to_world(np.argwhere(grid.occupied()))
    return np.min(np.linalg.norm(xy[:, None, :] - centres[None], axis=2), axis=1)


def test_distance_field_is_the_distance_to_the_nearest_occupied_centre():
    grid = _random_grid()
    d = distance_field(grid)
    cells = np.argwhere(np.ones(grid.shape, dtype=bool))
    np.testing.assert_allclose(d.ravel(), _brute_distance(grid, grid.cell_to_world(cells)), atol=1e-12)
    assert np.all(d[grid.occupied()] == 0)
    assert distance_field(grid, max_distance=0.25).max() == 0.25
    assert np.all(np.isinf(distance_field(OccupancyGrid(np.zeros((3, 4)), 0.1, [0.0, 0.0]))))


def test_likelihood_field_against_the_beam_model_by_brute_force():
    grid = _random_grid(1)
    sigma, z_hit, z_rand, zmax, cap = 0.08, 0.8, 0.2, 8.0, 1.0
    field = LikelihoodField.from_grid(grid, sigma=sigma, z_hit=z_hit, z_rand=z_rand, max_range=zmax,
                                      max_distance=cap)  # fmt: skip
    rng = np.random.default_rng(2)
    poses = np.column_stack([rng.uniform(0, 3, 7), rng.uniform(1, 4, 7), rng.uniform(-3, 3, 7)])
    angles = np.linspace(-1.5, 1.5, 25)
    ranges = rng.uniform(0.2, 9.0, 25)
    ranges[3] = np.nan
    got = field.log_likelihood(poses, ranges, angles, min_range=0.3)
    expected = []
    for x, y, th in poses:
        total = 0.0
        for r, a in zip(ranges, angles, strict=True):
            if not (np.isfinite(r) and 0.3 <= r < zmax):
                continue
            end = np.array([x + r * np.cos(th + a), y + r * np.sin(th + a)])
            ij = grid.world_to_cell(end)
            d = min(_brute_distance(grid, grid.cell_to_world(ij)[None])[0], cap) if grid.contains(ij) else cap
            total += np.log(
                z_hit * np.exp(-0.5 * (d / sigma) ** 2) / np.sqrt(2 * np.pi) / sigma + z_rand / zmax
            )
        expected.append(total)
    np.testing.assert_allclose(got, expected, rtol=1e-12)
    with pytest.raises(InputError, match="sigma"):
        LikelihoodField.from_grid(grid, sigma=0.0, max_range=zmax)
