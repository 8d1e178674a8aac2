"""The voxel-hash local map: the per-voxel cap, dropping far voxels, scans inserted at a pose, scan-to-map
registration on it, and saving it as PLY."""

from __future__ import annotations

import numpy as np
import pytest

from locmap.data.formats.ply import read_ply, write_ply
from locmap.errors import InputError
from locmap.mapping import VoxelHashMap
from locmap.registration import exp_left, icp, log_left


def test_each_voxel_keeps_its_first_points_up_to_the_cap():
    rng = np.random.default_rng(0)
    cell_a = rng.uniform(0.0, 0.5, (30, 3))
    cell_b = rng.uniform(0.0, 0.5, (4, 3)) + [1.0, 0.0, 0.0]
    m = VoxelHashMap(voxel=0.5, max_points=10)
    assert m.add(np.vstack([cell_a[:6], cell_b])) == 10
    assert m.add(cell_a[6:]) == 4  # cell a had 6, room for 4 more: the first 4 of the new ones
    kept = m.points()
    assert len(m) == 14 and m.voxels() == 2
    assert np.array_equal(kept[:6], cell_a[:6]) and np.array_equal(kept[10:], cell_a[6:10])
    assert m.add(cell_a) == 0


def test_far_voxels_are_dropped_by_their_centre():
    m = VoxelHashMap(voxel=1.0, max_points=5, max_distance=10.0, dim=2)
    m.add(np.array([[9.2, 0.1], [10.6, 0.2], [-3.0, 4.0], [0.0, 20.0]]))
    # cell centres (9.5, 0.5) at 9.51 m and (-2.5, 4.5) at 5.1 m stay; (10.5, 0.5) at 10.5 m, (0.5, 20.5) go
    assert m.remove_far([0.0, 0.0]) == 2
    assert np.array_equal(m.points(), [[9.2, 0.1], [-3.0, 4.0]])


def test_scan_to_map_registration_recovers_the_pose(tmp_path):
    """Scans of a room's walls seen from known poses build the map; a new scan is registered to it."""
    rng = np.random.default_rng(1)

    def room_scan(n):  # points on the six walls of a 10 x 8 x 3 m room with a pillar, in the room frame
        face = rng.integers(0, 7, n)
        p = rng.uniform([-5, -4, 0], [5, 4, 3], (n, 3))
        p[face == 0, 0], p[face == 1, 0] = -5, 5
        p[face == 2, 1], p[face == 3, 1] = -4, 4
        p[face == 4, 2], p[face == 5, 2] = 0, 3
        p[face == 6, :2] = [1.0, 1.0] + 0.4 * np.column_stack(
            [np.cos(p[face == 6, 0]), np.sin(p[face == 6, 0])]
        )
        return p

    poses = [exp_left([0.5 * i, 0.2 * i, 0.0, 0.0, 0.0, 0.1 * i]) for i in range(3)]
    m = VoxelHashMap(voxel=0.25, max_points=8, max_distance=30.0)
    for T in poses:
        world = room_scan(6000)
        m.update((world - T[:3, 3]) @ T[:3, :3], T)  # the scan in the sensor frame, inserted at its pose
    assert 0 < len(m) <= 8 * m.voxels()
    T_true = exp_left([1.6, 0.7, 0.02, 0.0, 0.01, 0.33])
    world = room_scan(3000)
    scan = (world - T_true[:3, 3]) @ T_true[:3, :3] + rng.normal(0, 0.005, (3000, 3))
    r = icp(scan, m.points(), poses[-1], method="p2plane", max_distance=1.0)
    err = log_left(T_true @ np.linalg.inv(r.T))
    assert np.linalg.norm(err[:3]) < 0.01 and np.linalg.norm(err[3:]) < np.radians(0.1)
    write_ply(tmp_path / "map.ply", m.points(), binary=True)
    assert np.array_equal(read_ply(tmp_path / "map.ply").xyz, m.points())


def test_map_arguments():
    with pytest.raises(InputError, match="voxel > 0"):
        VoxelHashMap(voxel=0.0)
    m = VoxelHashMap(voxel=0.1, dim=2)
    with pytest.raises(InputError, match="points must have shape"):
        m.add(np.zeros((3, 3)))
    with pytest.raises(InputError, match="T_map_scan must have shape"):
        m.update(np.zeros((3, 2)), np.eye(4))
