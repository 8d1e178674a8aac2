"""Absolute positioning: trilateration, triangulation, multilateration with clock bias, beacon pose, DOP."""

from .beacon_pose import align_points, beacon_pose
from .calibration import calibrate_ranges
from .dop import DOP, dop
from .fix import Fix
from .multilateration import multilaterate
from .robust import ransac_trilaterate
from .triangulation import triangulate, triangulate_three
from .trilateration import circle_intersection, trilaterate, trilaterate_circles, trilaterate_linear
from .virtual import virtual_beacons, virtual_bearings

__all__ = [
    "DOP",
    "Fix",
    "align_points",
    "beacon_pose",
    "calibrate_ranges",
    "circle_intersection",
    "dop",
    "multilaterate",
    "ransac_trilaterate",
    "triangulate",
    "triangulate_three",
    "trilaterate",
    "trilaterate_circles",
    "trilaterate_linear",
    "virtual_beacons",
    "virtual_bearings",
]
