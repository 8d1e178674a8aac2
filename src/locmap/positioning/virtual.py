"""Virtual beacons (the chapter's variation of triangulation, Section 12.4.2): a range or bearing taken at an
earlier pose is reused now by moving its beacon by the motion the odometry recorded since.

If the robot was at ``T_then = T_now o d`` (``d`` = [dx, dy, dtheta], the earlier pose in the current body
frame, from odometry), a range r to beacon b taken then satisfies |p_then - b| = r, and p_then = p_now +
R(theta_now) [dx, dy], so |p_now - b'| = r with the virtual beacon b' = b - R(theta_now) [dx, dy]. A bearing
phi taken then is, against the current axis, phi + dtheta toward b'.
"""

from __future__ import annotations

import numpy as np

from .._checks import as_points
from ..errors import InputError
from ..geometry import se2
from ..geometry.angles import wrap

__all__ = ["earlier_in_current", "virtual_beacons", "virtual_bearings"]


def earlier_in_current(poses_then, pose_now) -> np.ndarray:
    """The earlier odometry poses ``(M, 3)`` expressed in the body frame of the current one ``(3,)``."""
    return se2.relative(np.asarray(pose_now, dtype=float), np.asarray(poses_then, dtype=float))


def virtual_beacons(beacons, earlier, heading: float) -> np.ndarray:
    """Virtual beacon positions ``(M, 2)`` [m]: ``beacons`` ``(M, 2)`` moved by -R(heading) [dx, dy].

    ``earlier`` ``(M, 3)`` are the poses where each range was taken, in the current body frame
    (``earlier_in_current``); ``heading`` the current heading in the beacons' frame [rad].
    """
    b = as_points(beacons, "beacons", 2)
    d = as_points(earlier, "earlier", 3)
    if len(d) != len(b):
        raise InputError(f"earlier must have one row per beacon ({len(b)}), got {len(d)}")
    c, s = np.cos(heading), np.sin(heading)
    shift = np.column_stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1]])
    return b - shift


def virtual_bearings(bearings, earlier) -> np.ndarray:
    """Bearings ``(M,)`` taken at the ``earlier`` poses, restated against the current axis: phi + dtheta."""
    d = as_points(earlier, "earlier", 3)
    return wrap(np.asarray(bearings, dtype=float) + d[:, 2])
