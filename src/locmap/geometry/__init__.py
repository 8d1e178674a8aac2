"""Geometry: angles, SE(2), SO(3) and SE(3) operations, quaternions (scalar first), Euler angles, WGS-84.

The modules are namespaces (``se2.compose``, ``se3.compose``, ``so3.exp`` ...) because the group operations
share names.
"""

from .._lazy import exports

__all__, __getattr__, __dir__ = exports(
    __name__,
    {
        "angles": ("angles", "angle_diff", "circular_mean", "circular_std", "wrap"),
        "kabsch": ("kabsch",),
        "se2": ("se2",),
        "se3": ("se3",),
        "so3": ("so3",),
        "wgs84": ("wgs84",),
    },
)
