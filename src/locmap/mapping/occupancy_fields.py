"""The distance field of an occupancy grid and the likelihood field of a range finder on it.

The distance field holds, per cell, the Euclidean distance [m] from its centre to the nearest occupied cell's
centre (scipy's exact Euclidean distance transform): the lecture's distance map. The likelihood field beam
model (Thrun, Burgard and Fox, *Probabilistic Robotics*, Table 6.3) scores a beam's end point by the distance
d to the nearest obstacle, p = z_hit N(d; 0, sigma_hit^2) + z_rand / z_max; end points off the map take the
largest distance of the field, beams without a return (r >= z_max) are skipped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import distance_transform_edt

from ..errors import InputError
from .occupancy import OccupancyGrid

__all__ = ["LikelihoodField", "distance_field"]


def distance_field(
    grid: OccupancyGrid, threshold: float = 0.65, max_distance: float | None = None
) -> np.ndarray:
    """Distance [m] (ny, nx) from each cell centre to the nearest cell with probability above ``threshold``
    (0 on those cells), capped at ``max_distance``; inf everywhere when no cell is occupied."""
    occupied = grid.occupied(threshold)
    if not occupied.any():
        return np.full(grid.shape, np.inf)
    d = distance_transform_edt(~occupied, sampling=grid.resolution)
    return d if max_distance is None else np.minimum(d, max_distance)


@dataclass(frozen=True)
class LikelihoodField:
    """Per-cell log p of a beam ending there (module docstring), on the grid's lattice: ``log_p`` (ny, nx),
    with ``resolution`` [m] and ``origin`` (x, y) [m]; ``log_p_outside`` for end points off the map; the
    ``max_range`` and hit noise ``sigma`` [m] it was made with."""

    log_p: np.ndarray
    resolution: float
    origin: np.ndarray
    log_p_outside: float
    max_range: float
    sigma: float = float("nan")

    @classmethod
    def from_grid(
        cls,
        grid: OccupancyGrid,
        *,
        sigma: float = 0.05,
        z_hit: float = 0.9,
        z_rand: float = 0.1,
        max_range: float,
        threshold: float = 0.65,
        max_distance: float = 2.0,
    ) -> LikelihoodField:
        """The field of ``grid``'s cells above ``threshold``: hit noise ``sigma`` [m], mixture weights
        ``z_hit`` and ``z_rand``, range ``max_range`` [m]; distances capped at ``max_distance`` [m]."""
        if not (sigma > 0 and max_range > 0 and z_hit >= 0 and z_rand >= 0 and z_hit + z_rand > 0):
            raise InputError(f"need sigma, max_range > 0 and z_hit, z_rand >= 0; got {sigma}, {max_range}, "
                             f"{z_hit}, {z_rand}")  # fmt: skip
        d = distance_field(grid, threshold, max_distance)
        log_p = _log_p(d, sigma, z_hit, z_rand, max_range)
        outside = float(_log_p(np.array(max_distance), sigma, z_hit, z_rand, max_range))
        return cls(log_p, grid.resolution, grid.origin.copy(), outside, float(max_range), float(sigma))

    def log_likelihood(self, poses, ranges, angles, min_range: float = 0.0) -> np.ndarray:
        """sum over beams of log p(z_b | pose) (P,) for sensor ``poses`` (P, 3) and one scan's ``ranges``
        (B,) [m] at ``angles`` (B,) [rad]; beams outside [min_range, max_range) are skipped."""
        poses = np.asarray(poses, dtype=float)
        r, a = np.asarray(ranges, dtype=float), np.asarray(angles, dtype=float)
        if poses.ndim != 2 or poses.shape[1] != 3 or r.shape != a.shape or r.ndim != 1:
            raise InputError(
                f"need poses (P, 3) and ranges, angles (B,); got {poses.shape}, {r.shape}, {a.shape}"
            )
        keep = np.isfinite(r) & (r >= min_range) & (r < self.max_range)
        r, a = r[keep], a[keep]
        return self.lookup(_endpoints(poses, r, a)).sum(axis=1)

    def lookup(self, xy) -> np.ndarray:
        """log p at points ``xy`` (..., 2) [m]: their cell's value, ``log_p_outside`` off the map."""
        xy = np.asarray(xy, dtype=float)
        j = np.floor((xy[..., 0] - self.origin[0]) / self.resolution).astype(np.int64)
        i = np.floor((xy[..., 1] - self.origin[1]) / self.resolution).astype(np.int64)
        ny, nx = self.log_p.shape
        inside = (i >= 0) & (i < ny) & (j >= 0) & (j < nx)
        out = np.full(xy.shape[:-1], self.log_p_outside)
        out[inside] = self.log_p[i[inside], j[inside]]
        return out


def _endpoints(poses, r, a) -> np.ndarray:
    """End points (P, B, 2) of beams (r, a) from each pose."""
    heading = poses[:, 2:3] + a
    return np.stack([poses[:, 0:1] + r * np.cos(heading), poses[:, 1:2] + r * np.sin(heading)], axis=-1)


def _log_p(d, sigma, z_hit, z_rand, max_range):
    gauss = np.exp(-0.5 * (d / sigma) ** 2) / (np.sqrt(2.0 * np.pi) * sigma)
    return np.log(z_hit * gauss + z_rand / max_range)
