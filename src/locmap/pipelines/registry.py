"""The one place pipelines register: ``TABLE``, a static table of name -> (module, summary).

Listing the pipelines (``locmap run --list``) reads the table and imports none of them. ``PIPELINES``
(name -> ``base.Pipeline``) and ``get`` import a pipeline's module when that pipeline is looked up; the
module defines ``PIPELINE``, of the same name and summary (a test checks that the two agree and that every
pipeline module is listed here).
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator, Mapping
from typing import TYPE_CHECKING, NamedTuple

from ..errors import SettingsError

if TYPE_CHECKING:
    from .base import Pipeline

__all__ = ["PIPELINES", "TABLE", "Entry", "Pipelines", "get"]


class Entry(NamedTuple):
    """A registered pipeline: its ``module`` in this package and its one-line ``summary``."""

    module: str
    summary: str


TABLE: dict[str, Entry] = {
    "pf-localization": Entry(
        "pf_localization",
        "Monte Carlo localization (particle filter, KLD-adaptive, kidnapping recovery) on a landmark map",
    ),
    "range-only": Entry(
        "range_only",
        "Range-only localization on beacons (EKF or particle filter), "
        "range scale and offset calibrated online",
    ),
    "grid-localization": Entry(
        "grid_localization",
        "Grid (histogram) localization over (x, y, theta) cells on a landmark map, from a uniform belief",
    ),
    "dead-reckoning": Entry(
        "dead_reckoning",
        "dead reckoning of the odometry through the drive model, with the propagated covariance",
    ),
    "graph-slam": Entry(
        "graph_slam",
        "Pose(-landmark) graph SLAM of a g2o/TORO/GTSAM file or a recording: sparse Gauss-Newton / LM",
    ),
    "gnss-wls": Entry(
        "gnss_wls",
        "GNSS position and clock bias per epoch by weighted least squares on corrected pseudoranges",
    ),
    "gnss-spp": Entry(
        "gnss_spp",
        "GPS single-point positioning per epoch from RINEX: broadcast orbits, atmosphere models, RAIM, Hatch",
    ),
    "gnss-ekf": Entry(
        "gnss_ekf",
        "GNSS EKF (position, velocity, clock bias and drift) over RINEX or Android pseudoranges and Doppler",
    ),
    "trilateration": Entry(
        "trilateration",
        "snapshot trilateration from beacon ranges with virtual beacons and a self-calibrated range model",
    ),
    "beacon-pose": Entry(
        "beacon_pose", "snapshot pose from range-bearing observations of two or more known landmarks"
    ),
    "triangulation": Entry(
        "triangulation", "snapshot pose from bearings alone to three or more known landmarks"
    ),
    "ekf-localization": Entry(
        "ekf_localization",
        "EKF against the known landmark map, commands calibrated online, NIS-gated range-bearing updates",
    ),
    "ukf-localization": Entry(
        "ukf_localization",
        "UKF against the known landmark map, commands calibrated online, NIS-gated range-bearing updates",
    ),
    "ekf-slam": Entry(
        "ekf_slam",
        "EKF-SLAM: pose and landmarks in one Gaussian, known or gated nearest-neighbour association",
    ),
    "fastslam": Entry(
        "fastslam",
        "FastSLAM 1.0/2.0: particles of paths with per-particle landmark EKFs shared copy-on-write",
    ),
    "cooperative-localization": Entry(
        "cooperative",
        "One EKF over all robots' poses: own commands, landmark readings "
        "and the robots' readings of each other",
    ),
    "laser-odometry": Entry(
        "laser_odometry",
        "2-D ICP laser odometry (scan-to-scan or scan-to-map) from the raw odometry's guess, with covariance",
    ),
    "place-recognition": Entry(
        "place_recognition",
        "Laser loop detection: Scan Context ring-key search, ICP verification, precision and recall",
    ),
    "laser-slam": Entry(
        "laser_slam",
        "Laser graph SLAM: ICP odometry and verified loop edges, robust incremental and batch solves",
    ),
    "occupancy-grid": Entry(
        "occupancy_grid",
        "occupancy grid mapping with known poses: log-odds, exact ray casting, map.pgm + map.yaml for ROS",
    ),
    "laser-mcl": Entry(
        "laser_mcl",
        "Monte Carlo localization of a laser on a grid map (likelihood field, KLD, global start, kidnapping)",
    ),
    "scan-to-map": Entry(
        "scan_to_map",
        "correlative scan-to-map matching on a grid map (two resolutions), alone or as an EKF measurement",
    ),
    "strapdown": Entry(
        "strapdown", "free strapdown inertial navigation from an initial alignment (no aiding): the drift"
    ),
    "gnss-ins": Entry(
        "gnss_ins",
        "GNSS-aided inertial navigation: 15-state error-state EKF at the IMU rate, NHC, ZUPT, RTS smoother",
    ),
}


class Pipelines(Mapping):
    """The pipelines by name, in ``TABLE``'s order; looking one up imports its module."""

    def __getitem__(self, name: str) -> Pipeline:
        return importlib.import_module(f"{__package__}.{TABLE[name].module}").PIPELINE

    def __contains__(self, name: object) -> bool:
        return name in TABLE

    def __iter__(self) -> Iterator[str]:
        return iter(TABLE)

    def __len__(self) -> int:
        return len(TABLE)


PIPELINES: Mapping[str, Pipeline] = Pipelines()


def get(name: str) -> Pipeline:
    """The pipeline called ``name`` (its module imported now); a SettingsError listing the valid names."""
    if name not in TABLE:
        raise SettingsError(f"unknown pipeline {name!r}; valid: {', '.join(TABLE) or '(none)'}")
    return PIPELINES[name]
