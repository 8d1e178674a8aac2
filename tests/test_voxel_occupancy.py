"""The 3-D hashed-voxel occupancy map against a wall in closed form."""

from __future__ import annotations

import numpy as np
import pytest

from locmap.errors import InputError
from locmap.mapping.occupancy import L_FREE, L_MAX, L_OCC
from locmap.mapping.voxel_occupancy import VoxelOccupancy


def _wall(n=400, seed=0):
    """Points on the wall x = 2.05 (mid-voxel at 0.1 m), y, z in [-1, 1), seen from the origin."""
    rng = np.random.default_rng(seed)
    return np.column_stack([np.full(n, 2.05), rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)])


def test_a_wall_is_occupied_the_space_before_it_free_and_each_voxel_updated_once():
    vox = VoxelOccupancy(0.1)
    pts = _wall()
    pts[0] = [2.05, 0.3, -0.2]  # the ray through the second point of ``between``
    updates = vox.insert(np.zeros(3), pts)
    assert updates == len(vox)
    occupied = vox.occupied()
    assert np.allclose(occupied[:, 0], 2.05) and len(occupied) == len(np.unique(vox.key(pts)))
    np.testing.assert_allclose(vox.probability(pts), 1 / (1 + np.exp(-L_OCC)))
    between = np.array([[0.55, 0.0, 0.0], [1.25, 0.3 * 1.25 / 2.05, -0.2 * 1.25 / 2.05]])
    np.testing.assert_allclose(vox.probability(between), 1 / (1 + np.exp(-L_FREE)))
    assert vox.probability(np.array([[3.0, 0.0, 0.0], [0.0, 0.0, 1.5]])).tolist() == [0.5, 0.5]
    for _ in range(10):
        vox.insert(np.zeros(3), pts)
    assert vox.probability(pts[:1])[0] == pytest.approx(1 / (1 + np.exp(-L_MAX)))


def test_far_points_clear_up_to_max_range_and_bad_input_is_refused():
    vox = VoxelOccupancy(0.2)
    vox.insert([0.0, 0.0, 0.0], np.array([[10.0, 0.0, 0.0]]), max_range=3.0)
    assert len(vox.occupied()) == 0 and vox.probability(np.array([[2.9, 0.0, 0.0]]))[0] < 0.5
    assert vox.probability(np.array([[3.5, 0.0, 0.0]]))[0] == 0.5
    with pytest.raises(InputError, match="points"):
        vox.insert(np.zeros(3), np.zeros((4, 2)))
