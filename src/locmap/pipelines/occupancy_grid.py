"""The ``occupancy-grid`` pipeline: occupancy grid mapping with known poses (Thrun Table 9.1).

Every scan is cast into a log-odds grid (``mapping.integrate_scans``: inverse sensor model, exact grid
traversal, each cell once per scan, clamping, no-return beams free up to ``free_range``) from the sensor
poses the recording's ground truth gives at the scan times: for the CARMEN corrected logs those are the
corrected poses, which is what "known poses" means here. The estimate is those poses (frame ``map``), so its
ATE is zero by construction; what the run measures is the map: map.pgm + map.yaml (+ map.png), scored by the
scorer's map agreement and coverage against the same scans.
"""

from __future__ import annotations

import numpy as np

from ..data.recording import Recording
from ..errors import SettingsError
from .base import Pipeline, Result
from .defaults import GRID_MAP
from .laser_maps import build_grid, map_section, scan_arrays

__all__ = ["PIPELINE", "run"]


def run(rec: Recording, settings: dict, rng: np.random.Generator, progress) -> Result:
    """Map ``rec``'s scans at its ground-truth poses (module docstring)."""
    t, ranges, angles = scan_arrays(rec)
    truth = rec.groundtruth
    if truth is None or not np.all(truth.covers(t)):
        raise SettingsError(f"recording {rec.name!r}: occupancy-grid needs the sensor poses at every scan")
    poses = truth.interpolate(t).planar
    grid = build_grid(poses, ranges, angles, settings)
    text = (
        f"{len(t)} scans of {len(angles)} beams cast at the recording's poses into {grid.resolution} m "
        "cells; the map's agreement with the scans is in the summary (map_agreement, map_coverage)."
    )
    return Result(
        t,
        poses,
        np.full((len(t), 3, 3), np.nan),
        grid=grid,
        scoring={"map_max_range_m": float(settings["max_range"])},
        counters={"scans": len(t), "beams": int(ranges.size)},
        sections=[map_section("Occupancy grid", grid, {"poses": poses[:, :2]}, text)],
    )


PIPELINE = Pipeline(
    "occupancy-grid",
    "occupancy grid mapping with known poses: log-odds, exact ray casting, map.pgm + map.yaml for ROS",
    settings=GRID_MAP,
    run=run,
)
