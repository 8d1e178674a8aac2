"""The one place pipelines register: ``TABLE``, a static table of name -> (module, summary, topic).

Listing the pipelines (``locmap run --list``) reads the table and imports none of them. ``PIPELINES``
(name -> ``base.Pipeline``) and ``get`` import a pipeline's module when that pipeline is looked up; the
module defines ``PIPELINE``, of the same name and summary (a test checks that the two agree and that every
pipeline module is listed here). ``topic`` is a key of ``TOPICS``: ``locmap run --list`` groups the pipelines
under those headings, in ``TOPICS``' order; a row that names none is listed under "other".
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator, Mapping
from typing import TYPE_CHECKING, NamedTuple

from ..errors import SettingsError

if TYPE_CHECKING:
    from .base import Pipeline

__all__ = ["PIPELINES", "TABLE", "TOPICS", "Entry", "Pipelines", "by_topic", "get"]

# topic -> heading, in the order ``locmap run --list`` shows them
TOPICS: dict[str, str] = {
    "odometry": "Odometry",
    "localization": "Localization on a known map",
    "positioning": "Positioning and GNSS",
    "slam": "SLAM",
    "inertial": "Inertial navigation",
    "laser": "Registration and laser",
    "mapping": "Mapping",
    "other": "Other",
}


class Entry(NamedTuple):
    """A registered pipeline: its ``module`` in this package, its one-line ``summary`` and its ``topic``
    (a key of ``TOPICS``; "other" when not given)."""

    module: str
    summary: str
    topic: str = "other"


TABLE: dict[str, Entry] = {
    "pf-localization": Entry(
        "pf_localization",
        "Monte Carlo localization (particle filter, KLD-adaptive, kidnapping recovery) on a landmark map",
        topic="localization",
    ),
    "range-only": Entry(
        "range_only",
        "Range-only localization on beacons (EKF or particle filter), "
        "range scale and offset calibrated online",
        topic="localization",
    ),
    "grid-localization": Entry(
        "grid_localization",
        "Grid (histogram) localization over (x, y, theta) cells on a landmark map, from a uniform belief",
        topic="localization",
    ),
    "dead-reckoning": Entry(
        "dead_reckoning",
        "dead reckoning of the odometry through the drive model, with the propagated covariance",
        topic="odometry",
    ),
    "graph-slam": Entry(
        "graph_slam",
        "Pose(-landmark) graph SLAM of a g2o/TORO/GTSAM file or a recording: sparse Gauss-Newton / LM",
        topic="slam",
    ),
    "gnss-wls": Entry(
        "gnss_wls",
        "GNSS position and clock bias per epoch by weighted least squares on corrected pseudoranges",
        topic="positioning",
    ),
    "gnss-spp": Entry(
        "gnss_spp",
        "GPS single-point positioning per epoch from RINEX: broadcast orbits, atmosphere models, RAIM, Hatch",
        topic="positioning",
    ),
    "gnss-ekf": Entry(
        "gnss_ekf",
        "GNSS EKF (position, velocity, clock bias and drift) over RINEX or Android pseudoranges and Doppler",
        topic="positioning",
    ),
    "trilateration": Entry(
        "trilateration",
        "snapshot trilateration from beacon ranges with virtual beacons and a self-calibrated range model",
        topic="positioning",
    ),
    "beacon-pose": Entry(
        "beacon_pose",
        "snapshot pose from range-bearing observations of two or more known landmarks",
        topic="positioning",
    ),
    "triangulation": Entry(
        "triangulation",
        "snapshot pose from bearings alone to three or more known landmarks",
        topic="positioning",
    ),
    "ekf-localization": Entry(
        "ekf_localization",
        "EKF against the known landmark map, commands calibrated online, NIS-gated range-bearing updates",
        topic="localization",
    ),
    "ukf-localization": Entry(
        "ukf_localization",
        "UKF against the known landmark map, commands calibrated online, NIS-gated range-bearing updates",
        topic="localization",
    ),
    "ekf-slam": Entry(
        "ekf_slam",
        "EKF-SLAM: pose and landmarks in one Gaussian, known or gated nearest-neighbour association",
        topic="slam",
    ),
    "fastslam": Entry(
        "fastslam",
        "FastSLAM 1.0/2.0: particles of paths with per-particle landmark EKFs shared copy-on-write",
        topic="slam",
    ),
    "cooperative-localization": Entry(
        "cooperative",
        "One EKF over all robots' poses: own commands, landmark readings "
        "and the robots' readings of each other",
        topic="localization",
    ),
    "laser-odometry": Entry(
        "laser_odometry",
        "2-D ICP laser odometry (scan-to-scan or scan-to-map) from the raw odometry's guess, with covariance",
        topic="laser",
    ),
    "place-recognition": Entry(
        "place_recognition",
        "Laser loop detection: Scan Context ring-key search, ICP verification, precision and recall",
        topic="laser",
    ),
    "laser-slam": Entry(
        "laser_slam",
        "Laser graph SLAM: ICP odometry and verified loop edges, robust incremental and batch solves",
        topic="slam",
    ),
    "occupancy-grid": Entry(
        "occupancy_grid",
        "occupancy grid mapping with known poses: log-odds, exact ray casting, map.pgm + map.yaml for ROS",
        topic="mapping",
    ),
    "laser-mcl": Entry(
        "laser_mcl",
        "Monte Carlo localization of a laser on a grid map (likelihood field, KLD, global start, kidnapping)",
        topic="localization",
    ),
    "scan-to-map": Entry(
        "scan_to_map",
        "correlative scan-to-map matching on a grid map (two resolutions), alone or as an EKF measurement",
        topic="laser",
    ),
    "strapdown": Entry(
        "strapdown",
        "free strapdown inertial navigation from an initial alignment (no aiding): the drift",
        topic="inertial",
    ),
    "gnss-ins": Entry(
        "gnss_ins",
        "GNSS-aided inertial navigation: 15-state error-state EKF at the IMU rate, NHC, ZUPT, RTS smoother",
        topic="inertial",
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


def by_topic() -> dict[str, list[str]]:
    """The pipeline names by topic, in ``TOPICS``' order, sorted within each; empty topics left out."""
    groups: dict[str, list[str]] = {topic: [] for topic in TOPICS}
    for name, entry in TABLE.items():
        groups.setdefault(entry.topic, []).append(name)
    return {topic: sorted(names) for topic, names in groups.items() if names}


def get(name: str) -> Pipeline:
    """The pipeline called ``name`` (its module imported now); a SettingsError listing the valid names."""
    if name not in TABLE:
        raise SettingsError(f"unknown pipeline {name!r}; valid: {', '.join(TABLE) or '(none)'}")
    return PIPELINES[name]
