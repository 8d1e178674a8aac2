"""The ``scan-to-map`` pipeline: map-matching localization by correlative scan-to-map matching.

As in ``laser-mcl`` the grid map is built from the first ``map_fraction`` of the recording's span at the
recording's poses, and localization runs on the scans after it with the raw odometry increments between
scans (the poses never reach the estimator). Each scan's beams are matched onto the map's likelihood field
by ``localization.scan_matching.correlative_match`` (two-resolution branch and bound over a ``window``
about the guess), the guess being the previous estimate moved by the odometry increment.

- ``mode="match"``: the estimate is the match itself, with its covariance (Olson's).
- ``mode="ekf"``: an EKF over the pose predicts with the increment (``IncrementModel``, increment noise
  ``odometry_std`` + ``odometry_scale`` |increment|) and takes the match as a pose measurement
  (``PoseMeasurement``, R = the match covariance scaled by ``r_scale`` plus ``r_floor``^2), NIS-gated at
  ``gate``; a rejected match leaves the prediction.

Start (``init``): ``mcl`` runs ``laser-mcl``'s filter from a uniform start over the free space until its
position spread stays below 0.1 m for three scans, then hands over its mean; ``truth`` starts at the
recording's pose of the first localized scan (evaluation only).
"""

from __future__ import annotations

import numpy as np

from ..data.formats.occupancy_map import map_files
from ..data.recording import Recording
from ..errors import SettingsError
from ..estimation import ekf
from ..estimation.gaussian import Gaussian
from ..localization.scan_matching import IncrementModel, PoseMeasurement, correlative_match
from ..registration import scan_points
from .base import Pipeline, Result, Setting
from .defaults import GRID_MAP, LASER_MCL
from .kinds import NON_NEGATIVE, POSITIVE, Choice, Integer, Number, Vector
from .laser_maps import map_first_part, map_section
from .laser_mcl import laser_filter

__all__ = ["INITS", "MODES", "OWN", "PIPELINE", "run"]


def run(rec: Recording, settings: dict, rng: np.random.Generator, progress) -> Result:
    """Map the first part of ``rec``, localize on the rest by scan-to-map matching (module docstring)."""
    if settings["mode"] not in MODES or settings["init"] not in INITS:
        raise SettingsError(f"mode must be one of {MODES} and init one of {INITS}")
    t, ranges, angles, increments, mapped, local, grid = map_first_part(rec, settings, "scan-to-map")
    filt = laser_filter(grid, settings)
    first, start, means, covs = _start(filt, rec, t, increments, ranges, angles, local, settings, rng)
    tracked, counts = _track(
        filt.fields[0], start, increments, ranges, angles, local[first:], settings, progress
    )
    means, covs = np.concatenate([means, tracked[0]]), np.concatenate([covs, tracked[1]])
    text = (
        f"Map from {np.count_nonzero(mapped)} scans; {len(local)} scans localized ({settings['mode']}), the "
        f"first {first} by {settings['init']}."
    )
    return Result(
        t[local],
        means,
        covs,
        files=map_files(grid),
        counters={
            "map_scans": int(np.count_nonzero(mapped)),
            "scans": len(local),
            "init_scans": first,
            **counts,
        },
        sections=[map_section("Map and scan-to-map localization", grid, {"estimate": means[:, :2]}, text)],
    )


def _start(filt, rec, t, increments, ranges, angles, local, settings, rng):
    """(scans used by the start, the start Gaussian, their means (K, 3) and covariances (K, 3, 3))."""
    if settings["init"] == "truth":
        pose = rec.groundtruth.interpolate(t[local[:1]]).planar[0]
        return 0, Gaussian(pose, np.diag([1e-4, 1e-4, 1e-4])), np.zeros((0, 3)), np.zeros((0, 3, 3))
    belief = filt.start(int(settings["particles"]), rng)
    means, covs, calm = [], [], 0
    for n, k in enumerate(local):
        belief, _ = filt.step(belief, np.zeros(3) if n == 0 else increments[k], ranges[k], angles, rng)
        mean, cov = belief.pose()
        means.append(mean)
        covs.append(cov)
        calm = calm + 1 if np.sqrt(0.5 * (cov[0, 0] + cov[1, 1])) < 0.1 else 0
        if calm >= 3 or n == len(local) - 2:
            return n + 1, Gaussian(mean, cov), np.array(means), np.array(covs)
    raise SettingsError("scan-to-map: too few scans to start")


def _track(field, belief, increments, ranges, angles, scans, settings, progress):
    """Means (K, 3) and covariances (K, 3, 3) over ``scans`` from ``belief`` (at the scan before the first),
    and the counts of matches kept and rejected."""
    window = (float(settings["window"][0]), float(settings["window"][0]), float(settings["window"][1]))
    use_ekf = settings["mode"] == "ekf"
    a0, da = float(angles[0]), float(angles[1] - angles[0])
    means, covs, rejected = [], [], 0
    steps = scans if progress is None else progress(scans, total=len(scans), desc="scan-to-map")
    for k in steps:
        u = np.asarray(increments[k], dtype=float)
        belief = ekf.predict(belief, IncrementModel(), u, _increment_cov(u, settings))
        pts = scan_points(ranges[k], a0, da, max_range=float(settings["max_range"]),
                          min_range=float(settings["min_range"]))[:: int(settings["beam_step"])]  # fmt: skip
        if len(pts) >= 3:
            match = correlative_match(field, pts, belief.mean, window=window)
            R = match.cov * float(settings["r_scale"]) + float(settings["r_floor"]) ** 2 * np.eye(3)
            if use_ekf:
                belief, info = ekf.update(
                    belief, match.pose, PoseMeasurement(), R, gate=float(settings["gate"])
                )
                rejected += int(not info.accepted)
            else:
                belief = Gaussian(match.pose, R)
        means.append(belief.mean)
        covs.append(belief.cov)
    return (np.array(means), np.array(covs)), {"matches_rejected": rejected}


def _increment_cov(u, settings) -> np.ndarray:
    """Increment noise: (odometry_std + odometry_scale |u|)^2 per component."""
    std = np.asarray(settings["odometry_std"], dtype=float) + float(settings["odometry_scale"]) * np.abs(u)
    return np.diag(std**2)


MODES = ("match", "ekf")
INITS = ("mcl", "truth")
OWN = (
    Setting("mode", "ekf", "", '"match" (the match alone) or "ekf" (the match as an EKF measurement)',
            Choice(*MODES)),
    Setting("init", "mcl", "", '"mcl" (a laser-mcl global start) or "truth" (evaluation)', Choice(*INITS)),
    Setting("window", [0.3, 0.2], "m, rad", "search half widths: translation, heading", Vector(2, gt=0.0)),
    Setting("match_beam_step", 1, "", "match every n-th beam", Integer(ge=1)),
    Setting("r_scale", 1.0, "", "scale of the match covariance in R", POSITIVE),
    Setting("r_floor", 0.02, "m, rad", "added to R's standard deviations", NON_NEGATIVE),
    Setting("gate", 0.999, "", "NIS gate of the match (chi-square probability)", Number(gt=0.0, lt=1.0)),
    Setting("odometry_std", [0.02, 0.02, 0.01], "m, m, rad", "increment noise floor", Vector(3, ge=0.0)),
    Setting("odometry_scale", 0.2, "", "increment noise per unit of increment", NON_NEGATIVE),
)  # fmt: skip

PIPELINE = Pipeline(
    "scan-to-map",
    "correlative scan-to-map matching on a grid map (two resolutions), alone or as an EKF measurement",
    settings=GRID_MAP + LASER_MCL + OWN,  # the map's and, for init="mcl", the start's
    run=run,
)
