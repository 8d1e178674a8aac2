"""The ``laser-mcl`` pipeline: Monte Carlo localization of the laser on a grid map of another part of the log.

The map is built (``occupancy-grid``'s mapping, ``laser_maps.build_grid``) from the scans in the first
``map_fraction`` of the recording's span at the recording's poses (the corrected poses of a CARMEN log:
the map a user would have been given). Localization runs on the scans after it (for ``localize_duration``
seconds, null: to the end) with ``localization.laser_mcl.LaserMCL``: a global start uniform over the map's
free space with ``particles`` particles, the odometry motion model (Table 5.6) on the raw increments between
scans (``laser_odometry.odometry_increments``: the last ODOM before a scan relative to the reset after the
one before), the likelihood field of every ``beam_step``-th beam, KLD-sized resampling and augmented MCL's
injections. The poses never reach the filter. ``kidnap`` [t, dx, dy, dtheta] adds a false increment at
``t`` seconds after the localization starts (the robot carried away unseen: the filter must recover).

Estimates: the weighted mean and covariance after each scan, in the map frame (alignment none). The map
used is written as map.pgm + map.yaml (+ map.png).
"""

from __future__ import annotations

import numpy as np

from ..data.formats.occupancy_map import map_files
from ..data.recording import Recording
from ..geometry import se2
from ..localization.laser_mcl import FreeSpace, LaserMCL
from ..localization.particle import MCL
from ..mapping.occupancy_fields import LikelihoodField
from .base import Pipeline, Result
from .defaults import GRID_MAP, LASER_MCL
from .laser_maps import map_first_part, map_section

__all__ = ["PIPELINE", "laser_filter", "run"]


def run(rec: Recording, settings: dict, rng: np.random.Generator, progress) -> Result:
    """Map the first part of ``rec``, localize on the rest (module docstring)."""
    t, ranges, angles, increments, mapped, local, grid = map_first_part(rec, settings, "laser-mcl")
    filt = laser_filter(grid, settings)
    means, covs, counts = _localize(filt, increments, ranges, angles, local, t, settings, rng, progress)
    text = (
        f"Map from {np.count_nonzero(mapped)} scans (the first {settings['map_fraction']:.0%} of the span), "
        f"localization on {len(local)} scans after it, from a uniform start over "
        f"{filt.mcl.sampler.area:.0f} m^2 of free space."
    )
    return Result(
        t[local],
        means,
        covs,
        files=map_files(grid),
        counters={"map_scans": int(np.count_nonzero(mapped)), "scans": len(local), **counts},
        sections=[map_section("Map and localization", grid, {"estimate": means[:, :2]}, text)],
    )


def laser_filter(grid, settings) -> LaserMCL:
    """The ``LaserMCL`` of this pipeline's ``settings`` on ``grid``."""
    sigmas = float(settings["sigma"]) * 2.0 ** np.arange(int(settings["sigma_levels"]))
    fields = tuple(
        LikelihoodField.from_grid(
            grid,
            sigma=float(s),
            z_hit=1.0 - float(settings["z_rand"]),
            z_rand=float(settings["z_rand"]),
            max_range=float(settings["max_range"]),
            max_distance=max(2.0, 4.0 * float(s)),
        )  # fmt: skip
        for s in sigmas
    )
    free = FreeSpace(grid)
    lo, hi = grid.origin, grid.origin + np.array(grid.shape[::-1]) * grid.resolution
    mcl = MCL(
        (lo[0], hi[0], lo[1], hi[1]),
        resample_threshold=float(settings["resample_threshold"]),
        kld=True,
        kld_epsilon=float(settings["kld_epsilon"]),
        kld_bin=tuple(settings["kld_bin"]),
        n_min=int(settings["n_min"]),
        n_max=int(settings["particles"]),
        alpha_slow=float(settings["alpha_slow"]),
        alpha_fast=float(settings["alpha_fast"]),
        inject_ratio=float(settings["inject_ratio"]),
        regularize=True,
        sampler=free,
    )
    return LaserMCL(fields, mcl, tuple(settings["alphas"]), int(settings["beam_step"]),
                    float(settings["beam_weight"]), float(settings["min_range"]),
                    float(settings["ess_target"]))  # fmt: skip


def _localize(filt, increments, ranges, angles, local, t, settings, rng, progress):
    """Means (K, 3), covariances (K, 3, 3) and counts of the filter over the scans ``local``."""
    kidnap = settings["kidnap"]
    at = -1 if kidnap is None else int(np.searchsorted(t[local], t[local[0]] + kidnap[0]))
    belief = filt.start(int(settings["particles"]), rng)
    means, covs, sizes, injected = [], [], [], 0
    steps = local if progress is None else progress(local, total=len(local), desc="laser-mcl")
    for n, k in enumerate(steps):
        u = np.zeros(3) if n == 0 else increments[k]
        if n == at:
            u = se2.compose(u, np.asarray(kidnap[1:], dtype=float))
        belief, info = filt.step(belief, u, ranges[k], angles, rng)
        mean, cov = belief.pose()
        means.append(mean)
        covs.append(cov)
        sizes.append(info.particles)
        injected += int(info.injection > 0)
    counts = {"particles_min": int(min(sizes)), "particles_max": int(max(sizes)), "injections": injected}
    return np.array(means), np.array(covs), counts


PIPELINE = Pipeline(
    "laser-mcl",
    "Monte Carlo localization of a laser on a grid map (likelihood field, KLD, global start, kidnapping)",
    settings=GRID_MAP + LASER_MCL,
    run=run,
)
