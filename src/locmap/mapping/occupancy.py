"""Occupancy grid mapping with known poses: a log-odds grid and the inverse sensor model of planar scans.

Each cell holds the log odds l = log(p / (1 - p)) of being occupied; a scan adds its inverse sensor model
and the prior's log odds (0 here, p = 0.5) cancel (Thrun, Burgard and Fox, *Probabilistic Robotics*, Table
9.1 / (9.7): l_t = l_{t-1} + inverse_sensor_model - l_0). The update is clamped to [l_min, l_max] so that a
cell can change its mind (OctoMap's clamping policy, Hornung et al. 2013).

Cells: cell [i, j] (row i along y, column j along x, as ``log_odds[i, j]`` indexes it) covers
[origin_x + j res, origin_x + (j + 1) res) x [origin_y + i res, origin_y + (i + 1) res).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = [
    "L_FREE",
    "L_MAX",
    "L_MIN",
    "L_OCC",
    "OccupancyGrid",
    "integrate_scans",
    "log_odds",
    "scan_endpoints",
]

L_OCC = 0.85  # log odds a return adds to its end cell (p = 0.70)
L_FREE = -0.4  # log odds a beam adds to each cell it crosses (p = 0.40)
L_MIN, L_MAX = -2.0, 3.5  # clamping bounds (p = 0.12 and 0.97, OctoMap's defaults)


def log_odds(p) -> np.ndarray:
    """log(p / (1 - p)) of probabilities ``p``."""
    p = np.asarray(p, dtype=float)
    return np.log(p) - np.log1p(-p)


@dataclass
class OccupancyGrid:
    """A planar log-odds occupancy grid: ``log_odds`` (ny, nx), cells of ``resolution`` [m] and ``origin``
    (x, y) [m], the lower-left corner of cell [0, 0] (the module docstring gives the cell convention)."""

    log_odds: np.ndarray
    resolution: float
    origin: np.ndarray

    def __post_init__(self):
        self.log_odds = np.asarray(self.log_odds, dtype=float)
        self.origin = np.asarray(self.origin, dtype=float).reshape(-1)
        if self.log_odds.ndim != 2:
            raise InputError(f"log_odds must be (ny, nx), got shape {self.log_odds.shape}")
        if self.origin.shape != (2,) or not np.all(np.isfinite(self.origin)):
            raise InputError(f"origin must be a finite (x, y), got {self.origin}")
        if not (np.isfinite(self.resolution) and self.resolution > 0):
            raise InputError(f"resolution must be > 0 m, got {self.resolution}")
        self.resolution = float(self.resolution)

    @property
    def shape(self) -> tuple[int, int]:
        return self.log_odds.shape

    def probabilities(self) -> np.ndarray:
        """p = 1 - 1 / (1 + exp(l)) per cell (ny, nx)."""
        return 0.5 * (1.0 + np.tanh(0.5 * self.log_odds))

    def occupied(self, threshold: float = 0.65) -> np.ndarray:
        """Cells whose probability exceeds ``threshold`` (ny, nx) bool."""
        return self.probabilities() > threshold

    def free(self, threshold: float = 0.196) -> np.ndarray:
        """Cells whose probability is below ``threshold`` (ny, nx) bool (map_server's free_thresh)."""
        return self.probabilities() < threshold

    def world_to_cell(self, xy) -> np.ndarray:
        """Integer cell indices (..., 2) as (i, j) = (row, column) of points ``xy`` (..., 2) [m]; they may lie
        outside the grid (``contains`` says which do not)."""
        xy = np.asarray(xy, dtype=float)
        if xy.shape[-1:] != (2,):
            raise InputError(f"xy must be (..., 2), got shape {xy.shape}")
        ji = np.floor((xy - self.origin) / self.resolution).astype(np.int64)
        return ji[..., ::-1]

    def cell_to_world(self, ij) -> np.ndarray:
        """The centres (..., 2) [m] (x, y) of cells ``ij`` (..., 2) given as (row, column)."""
        ij = np.asarray(ij, dtype=float)
        if ij.shape[-1:] != (2,):
            raise InputError(f"ij must be (..., 2), got shape {ij.shape}")
        return self.origin + (ij[..., ::-1] + 0.5) * self.resolution

    def contains(self, ij) -> np.ndarray:
        """Whether cells ``ij`` (..., 2) lie inside the grid (...,) bool."""
        ij = np.asarray(ij)
        ny, nx = self.shape
        return (ij[..., 0] >= 0) & (ij[..., 0] < ny) & (ij[..., 1] >= 0) & (ij[..., 1] < nx)

    def extent(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) [m] of the grid's outer edges (matplotlib's ``extent``)."""
        ny, nx = self.shape
        x0, y0 = self.origin
        return (x0, x0 + nx * self.resolution, y0, y0 + ny * self.resolution)

    def grown(self, lo, hi) -> OccupancyGrid:
        """This grid padded with unknown cells (log odds 0), on the same lattice, to cover the box
        [lo, hi] (x, y) [m]; the grid itself where it already does."""
        res = self.resolution
        ny, nx = self.shape
        below = np.maximum(np.ceil((self.origin - np.asarray(lo, dtype=float)) / res), 0).astype(int)
        top = self.origin + np.array([nx, ny]) * res
        above = np.maximum(np.floor((np.asarray(hi, dtype=float) - top) / res) + 1, 0).astype(int)
        if not (below.any() or above.any()):
            return self
        padded = np.pad(self.log_odds, ((below[1], above[1]), (below[0], above[0])))
        return OccupancyGrid(padded, res, self.origin - below * res)


def integrate_scans(
    grid: OccupancyGrid | None,
    poses,
    ranges,
    angles,
    *,
    max_range: float,
    resolution: float = 0.05,
    min_range: float = 0.0,
    free_range: float | None = None,
    l_occ: float = L_OCC,
    l_free: float = L_FREE,
    l_min: float = L_MIN,
    l_max: float = L_MAX,
) -> OccupancyGrid:
    """``grid`` (or an empty grid of ``resolution`` [m]) updated with scans, grown to hold them.

    ``poses`` (N, 3) are the sensor poses x, y, theta [m, rad] in the map frame, ``ranges`` (N, B) [m] the
    beams at ``angles`` (B,) [rad] in the sensor frame. A return in [``min_range``, ``max_range``) marks its
    end cell occupied (+``l_occ``) and the cells its beam crosses free (+``l_free``, exact grid traversal);
    a beam with no return (r >= ``max_range``, NaN or inf) marks the cells free up to ``free_range`` [m]
    (default ``max_range``; 0 ignores such beams); shorter returns are ignored. Each cell is updated at most
    once per scan (a hit wins over free space) and clamped to [``l_min``, ``l_max``] (the module docstring).
    The input grid is not modified.
    """
    poses, ranges, angles = _scan_arrays(poses, ranges, angles)
    free_range = float(max_range if free_range is None else free_range)
    if not (max_range > 0 and min_range >= 0 and free_range >= 0):
        raise InputError(
            f"need max_range > 0, min_range >= 0, free_range >= 0; got {max_range}, {min_range}, {free_range}"
        )
    if not (l_free < 0.0 < l_occ and l_min < 0.0 < l_max):
        raise InputError(
            f"need l_free < 0 < l_occ and l_min < 0 < l_max, got {l_free}, {l_occ}, {l_min}, {l_max}"
        )
    lo, hi = _bounds(poses, ranges, angles, max_range, free_range)
    if grid is None:
        if not (np.isfinite(resolution) and resolution > 0):
            raise InputError(f"resolution must be > 0 m, got {resolution}")
        start = np.floor(lo / resolution) * resolution
        grid = OccupancyGrid(np.zeros((1, 1)), resolution, start)
    grid = grid.grown(lo, hi)
    out = OccupancyGrid(grid.log_odds.copy(), grid.resolution, grid.origin)
    if len(poses):
        from .occupancy_raycast import cast_scans  # numba compiles on first use: imported only to cast rays

        cast_scans(
            out.log_odds,
            out.origin,
            out.resolution,
            poses,
            ranges,
            angles,
            float(max_range),
            float(min_range),
            free_range,
            float(l_occ),
            float(l_free),
            float(l_min),
            float(l_max),
        )
    return out


def _scan_arrays(poses, ranges, angles):
    poses = np.ascontiguousarray(poses, dtype=float)
    ranges = np.ascontiguousarray(ranges, dtype=float)
    angles = np.ascontiguousarray(angles, dtype=float)
    if poses.ndim != 2 or poses.shape[1] != 3 or not np.all(np.isfinite(poses)):
        raise InputError(f"poses must be finite (N, 3), got shape {poses.shape}")
    if angles.ndim != 1 or not np.all(np.isfinite(angles)):
        raise InputError(f"angles must be finite (B,), got shape {angles.shape}")
    if ranges.shape != (len(poses), len(angles)):
        raise InputError(f"ranges must be (N, B) = ({len(poses)}, {len(angles)}), got shape {ranges.shape}")
    return poses, ranges, angles


def _bounds(poses, ranges, angles, max_range, free_range):
    """The box (lo, hi) (x, y) [m] holding the sensor positions and every beam's end."""
    returned = np.isfinite(ranges) & (ranges < max_range)
    length = np.where(returned, ranges, free_range)
    a = poses[:, 2:3] + angles
    x = poses[:, 0:1] + length * np.cos(a)
    y = poses[:, 1:2] + length * np.sin(a)
    pts = np.concatenate([poses[:, :2], np.column_stack([x.ravel(), y.ravel()])])
    if len(pts) == 0:
        return np.zeros(2), np.zeros(2)
    return pts.min(axis=0), pts.max(axis=0)


def scan_endpoints(poses, ranges, angles, *, max_range: float, min_range: float = 0.0) -> np.ndarray:
    """The end points (M, 2) [m], in the poses' frame, of the beams with a return in [min_range,
    max_range), scan by scan and beam by beam."""
    poses, ranges, angles = _scan_arrays(poses, ranges, angles)
    keep = np.isfinite(ranges) & (ranges >= min_range) & (ranges < max_range)
    a = poses[:, 2:3] + angles
    x = poses[:, 0:1] + ranges * np.cos(a)
    y = poses[:, 1:2] + ranges * np.sin(a)
    return np.column_stack([x[keep], y[keep]])
