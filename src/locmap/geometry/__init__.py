"""Geometry: angles, SE(2), SO(3) and SE(3) operations, quaternions (scalar first), Euler angles, WGS-84.

The modules are namespaces (``se2.compose``, ``se3.compose``, ``so3.exp`` ...) because the group operations
share names.
"""

from . import angles, kabsch, se2, se3, so3, wgs84
from .angles import angle_diff, circular_mean, circular_std, wrap

__all__ = [
    "angle_diff",
    "angles",
    "circular_mean",
    "circular_std",
    "kabsch",
    "se2",
    "se3",
    "so3",
    "wgs84",
    "wrap",
]
