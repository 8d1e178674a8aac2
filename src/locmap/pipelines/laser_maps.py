"""Shared steps of the grid-map pipelines (occupancy-grid, laser-mcl, scan-to-map): a recording's scans as
arrays, the grid settings, the map built from scans at known poses, the map's score and report section."""

from __future__ import annotations

import numpy as np

from ..data.recording import Recording
from ..errors import SettingsError
from ..evaluation import scoring
from ..mapping.occupancy import OccupancyGrid, integrate_scans, log_odds
from ..report.html import Section
from .base import Result
from .laser_odometry import odometry_increments

__all__ = ["build_grid", "map_first_part", "split_scans", "grid_scores", "map_section", "scan_arrays"]


def scan_arrays(rec: Recording) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Scan times (N,), ranges (N, B) [m] and beam angles (B,) [rad] of ``rec``'s scans (one beam layout)."""
    if "scans" not in rec:
        raise SettingsError(f"recording {rec.name!r} has no laser scans")
    scans = rec["scans"]
    widths = np.diff(scans.offsets)
    if len(scans) == 0 or np.any(widths != widths[0]):
        raise SettingsError(
            f"recording {rec.name!r}: the scans need one beam count, got {sorted(set(widths))}"
        )
    a0, da = np.asarray(scans["angle_min"], float), np.asarray(scans["angle_increment"], float)
    if np.ptp(a0) > 1e-9 or np.ptp(da) > 1e-9:
        raise SettingsError(f"recording {rec.name!r}: the scans need one beam layout (angle_min, increment)")
    ranges = np.asarray(scans.ragged["ranges"], dtype=float).reshape(len(scans), int(widths[0]))
    return np.asarray(scans.t, dtype=float), ranges, a0[0] + da[0] * np.arange(ranges.shape[1])


def build_grid(poses, ranges, angles, settings: dict, grid: OccupancyGrid | None = None) -> OccupancyGrid:
    """The grid of the ``defaults.GRID_MAP`` settings from scans at known sensor ``poses`` (N, 3)."""
    return integrate_scans(
        grid,
        poses,
        ranges,
        angles,
        max_range=float(settings["max_range"]),
        resolution=float(settings["resolution"]),
        min_range=float(settings["min_range"]),
        free_range=float(settings["free_range"]),
        l_occ=float(log_odds(settings["p_occ"])),
        l_free=float(log_odds(settings["p_free"])),
        l_min=float(log_odds(settings["p_min"])),
        l_max=float(log_odds(settings["p_max"])),
    )


def grid_scores(rec: Recording, result: Result, T_truth_estimate) -> dict:
    """The scorer's map agreement and coverage of ``result.grid`` against ``rec``'s scans at the truth."""
    t, ranges, angles = scan_arrays(rec)
    max_range = float(result.scoring.get("map_max_range_m", 40.0))
    return scoring.score_map(
        result.grid, t, ranges, angles, rec.groundtruth, T_truth_estimate, max_range=max_range
    )


def map_section(
    heading: str, grid: OccupancyGrid, paths: dict, text: str, stem: str = "map_figure"
) -> Section:
    """A report section with the map figure (``paths``: label -> (N, 2) drawn over it) and its size."""
    from ..plot.maps import grid_figure

    ny, nx = grid.shape
    rows = [
        ["cells", "resolution [m]", "size [m]", "occupied", "free"],
        [f"{nx} x {ny}", grid.resolution, f"{nx * grid.resolution:.1f} x {ny * grid.resolution:.1f}",
         int(grid.occupied().sum()), int(grid.free().sum())],
    ]  # fmt: skip
    caption = "Map (map.pgm / map.yaml): black occupied, white free, grey unknown"
    return Section(heading, [text], tables=[rows], figures=[(stem, grid_figure(grid, paths), caption)])


def map_first_part(rec: Recording, settings: dict, name: str):
    """What ``laser-mcl`` and ``scan-to-map`` start from: the scan times, ranges and angles, the raw odometry
    increments, the scans of the map (bool (N,)) and the indices of those to localize (``split_scans``), and
    the grid built from the first at the recording's poses."""
    t, ranges, angles = scan_arrays(rec)
    increments = odometry_increments(rec, settings)
    mapped, local = split_scans(t, settings)
    truth = rec.groundtruth
    if truth is None or not np.all(truth.covers(t[mapped])):
        raise SettingsError(f"recording {rec.name!r}: {name} builds its map from the poses of the first part")
    grid = build_grid(truth.interpolate(t[mapped]).planar, ranges[mapped], angles, settings)
    return t, ranges, angles, increments, mapped, local, grid


def split_scans(t, settings):
    """The scans that make the map (bool (N,)) and the indices of those localized (module docstring)."""
    frac = float(settings["map_fraction"])
    split = t[0] + frac * (t[-1] - t[0])
    mapped = t < split
    end = np.inf if settings["localize_duration"] is None else split + float(settings["localize_duration"])
    local = np.flatnonzero((t >= split) & (t <= end))
    if not mapped.any() or len(local) < 2:
        raise SettingsError(
            f"map_fraction {frac} leaves {mapped.sum()} scans to map and {len(local)} to localize"
        )
    return mapped, local
