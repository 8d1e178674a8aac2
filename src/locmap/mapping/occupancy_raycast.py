"""Compiled (numba) ray casting of planar scans into a log-odds grid, each cell updated once per scan.

numba is a dependency for this loop alone: the exact grid traversal of every beam (Amanatides and Woo,
"A fast voxel traversal algorithm for ray tracing", 1987) is a scalar loop per beam that numpy cannot
express without sampling the ray and sorting the samples per scan (``benchmarks/bench_grid.py`` times both).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["cast_scans"]


@njit(cache=True, nogil=True)
def cast_scans(
    log_odds,
    origin,
    resolution,
    poses,
    ranges,
    angles,
    max_range,
    min_range,
    free_range,
    l_occ,
    l_free,
    l_min,
    l_max,
):
    """Add the inverse sensor model of scans to ``log_odds`` (ny, nx) in place; the number of cell updates.

    Scan s is cast from ``poses[s]`` (x, y, theta of the sensor [m, rad]); beam b points at theta +
    ``angles[b]``. A return r in [``min_range``, ``max_range``) adds ``l_occ`` to its end cell and ``l_free``
    to every cell the beam crosses before it; a beam with no return (r >= max_range or not finite) adds
    ``l_free`` to the cells it crosses up to ``free_range`` [m] (none where free_range <= 0); shorter returns
    are ignored. Within one scan a cell is updated once, a hit taking precedence over free space, and each
    update is clamped to [``l_min``, ``l_max``]. ``origin`` is the lower-left corner of cell [0, 0].
    """
    ny, nx = log_odds.shape
    hit = np.zeros((ny, nx), dtype=np.int64)
    seen = np.zeros((ny, nx), dtype=np.int64)
    ends = np.empty((len(angles), 2))
    count = 0
    for s in range(poses.shape[0]):
        stamp = s + 1
        sx = (poses[s, 0] - origin[0]) / resolution
        sy = (poses[s, 1] - origin[1]) / resolution
        for b in range(len(angles)):
            r = ranges[s, b]
            a = poses[s, 2] + angles[b]
            returned = math.isfinite(r) and r < max_range
            length = r if returned else free_range
            ends[b, 0] = sx + length * math.cos(a) / resolution
            ends[b, 1] = sy + length * math.sin(a) / resolution
            if returned and r >= min_range:
                i, j = int(math.floor(ends[b, 1])), int(math.floor(ends[b, 0]))
                if 0 <= i < ny and 0 <= j < nx and hit[i, j] != stamp:
                    hit[i, j] = stamp
                    log_odds[i, j] = min(max(log_odds[i, j] + l_occ, l_min), l_max)
                    count += 1
        for b in range(len(angles)):
            r = ranges[s, b]
            returned = math.isfinite(r) and r < max_range
            if (returned and r < min_range) or (not returned and free_range <= 0.0):
                continue
            count += _traverse(log_odds, hit, seen, stamp, sx, sy, ends[b, 0], ends[b, 1], l_free, l_min)
    return count


@njit(cache=True, nogil=True)
def _traverse(log_odds, hit, seen, stamp, sx, sy, ex, ey, l_free, l_min):
    """Free-space updates along the segment (sx, sy) -> (ex, ey) in cell units, its end cell excluded."""
    ny, nx = log_odds.shape
    j, i = int(math.floor(sx)), int(math.floor(sy))
    tj, ti = int(math.floor(ex)), int(math.floor(ey))
    dx, dy = ex - sx, ey - sy
    step_j = 1 if dx > 0 else -1
    step_i = 1 if dy > 0 else -1
    inf = math.inf
    t_dx = abs(1.0 / dx) if dx != 0.0 else inf
    t_dy = abs(1.0 / dy) if dy != 0.0 else inf
    t_x = ((j + (step_j > 0)) - sx) / dx if dx != 0.0 else inf
    t_y = ((i + (step_i > 0)) - sy) / dy if dy != 0.0 else inf
    count = 0
    for _ in range(abs(tj - j) + abs(ti - i)):
        if 0 <= i < ny and 0 <= j < nx and hit[i, j] != stamp and seen[i, j] != stamp:
            seen[i, j] = stamp
            log_odds[i, j] = max(log_odds[i, j] + l_free, l_min)
            count += 1
        if t_x < t_y:
            t_x += t_dx
            j += step_j
        else:
            t_y += t_dy
            i += step_i
    return count
