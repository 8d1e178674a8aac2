"""Scores of an occupancy map against the scans drawn at reference poses (issue 17's map agreement).

On the run's own lattice (its resolution and origin), with its occupied threshold:

- **agreement**: the fraction of the run's occupied cells that lie within one cell (the 3 x 3 neighbourhood)
  of a cell hit by a scan end point from the reference poses;
- **coverage**: the fraction of cells hit by at least two reference end points that have an occupied cell of
  the run's map within one cell.

The reference poses are taken into the run's frame by ``T_run_reference``, the inverse of the trajectory
alignment the scorer reports (``T_truth_estimate``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import binary_dilation

from ..errors import InputError
from ..geometry import se2
from ..mapping.occupancy import OccupancyGrid, scan_endpoints

__all__ = ["MapScores", "map_agreement", "planar_transform"]


@dataclass(frozen=True)
class MapScores:
    """``agreement`` and ``coverage`` in [0, 1] (module docstring; NaN where their cell set is empty), with
    the counts they are fractions of: ``occupied_cells`` of the run, ``reference_cells`` hit twice."""

    agreement: float
    coverage: float
    occupied_cells: int
    reference_cells: int

    def metrics(self) -> dict:
        """The scores for metrics.json."""
        return {
            "map_agreement": self.agreement,
            "map_coverage": self.coverage,
            "map_occupied_cells": self.occupied_cells,
            "map_reference_cells": self.reference_cells,
        }


def map_agreement(
    grid: OccupancyGrid,
    reference_poses,
    ranges,
    angles,
    T_run_reference=None,
    *,
    max_range: float,
    min_range: float = 0.0,
    threshold: float = 0.65,
) -> MapScores:
    """Agreement and coverage (module docstring) of ``grid``'s cells above ``threshold`` against the end
    points of ``ranges`` (N, B) at ``angles`` (B,) from ``reference_poses`` (N, 3) (returns in [min_range,
    max_range) [m]); ``T_run_reference`` (3x3 SE(2) or 4x4) takes the reference frame into the run's
    (identity when None)."""
    T = planar_transform(T_run_reference)
    poses = np.asarray(reference_poses, dtype=float)
    if poses.ndim != 2 or poses.shape[1] != 3:
        raise InputError(f"reference_poses must be (N, 3), got shape {poses.shape}")
    moved = se2.compose(se2.from_matrix(T), poses) if len(poses) else poses
    ends = scan_endpoints(moved, ranges, angles, max_range=max_range, min_range=min_range)
    occupied = np.argwhere(grid.occupied(threshold))
    hits, counts = np.unique(grid.world_to_cell(ends), axis=0, return_counts=True)
    cells = np.concatenate([occupied, hits]) if len(hits) else occupied
    if len(cells) == 0:
        return MapScores(float("nan"), float("nan"), 0, 0)
    lo = cells.min(axis=0) - 1
    shape = tuple(cells.max(axis=0) - lo + 2)
    hit_mask = np.zeros(shape, dtype=bool)
    hit_mask[tuple((hits - lo).T)] = True
    twice = hits[counts >= 2] - lo
    occ_mask = np.zeros(shape, dtype=bool)
    occ_mask[tuple((occupied - lo).T)] = True
    near = np.ones((3, 3), dtype=bool)
    agreed = binary_dilation(hit_mask, near)[tuple((occupied - lo).T)]
    covered = binary_dilation(occ_mask, near)[tuple(twice.T)]
    return MapScores(_fraction(agreed), _fraction(covered), len(occupied), len(twice))


def planar_transform(T) -> np.ndarray:
    """A 3x3 SE(2) matrix from a 3x3 one, a 4x4 one (its x-y part and yaw) or None (identity)."""
    if T is None:
        return np.eye(3)
    T = np.asarray(T, dtype=float)
    if T.shape == (4, 4):
        T = T[np.ix_([0, 1, 3], [0, 1, 3])]
    if T.shape != (3, 3) or not np.all(np.isfinite(T)):
        raise InputError(f"T_run_reference must be a finite 3x3 or 4x4 matrix, got shape {T.shape}")
    return T


def _fraction(mask) -> float:
    return float(np.mean(mask)) if len(mask) else float("nan")
