"""TUM RGB-D trajectory files: one pose a line, ``t tx ty tz qx qy qz qw``, ``#`` comment lines.

The file writes the quaternion scalar last; locmap stores it scalar first. This module is the one place
where that conversion happens for TUM files.
"""

from __future__ import annotations

import numpy as np

from ...atomic import write_text
from ...errors import FormatError
from ..trajectory import Trajectory
from ._text import format_rows, read_rows

__all__ = ["LAYOUT", "QUAT_NORM_TOL", "format_tum", "read_tum", "write_tum"]

LAYOUT = "t tx ty tz qx qy qz qw"
QUAT_NORM_TOL = 1e-2


def read_tum(path) -> Trajectory:
    """Read a TUM file into a Trajectory (times [s], positions [m], quaternions normalized, scalar first).

    Raises FormatError naming the file and line for a malformed line or a quaternion whose norm is not
    within 1 +/- 0.01 (files often print quaternions to 4 digits, so they are normalized on reading).
    """
    values, lines = read_rows(path, 8, LAYOUT)
    quat = values[:, [7, 4, 5, 6]]
    norms = np.linalg.norm(quat, axis=1)
    bad = np.flatnonzero(np.abs(norms - 1.0) > QUAT_NORM_TOL)
    if bad.size:
        raise FormatError(
            path, int(lines[bad[0]]), f"quaternion qx qy qz qw has norm {norms[bad[0]]:.6g}, not 1"
        )
    return Trajectory(values[:, 0], values[:, 1:4], quat / norms[:, None])


def write_tum(path, traj: Trajectory) -> None:
    """Write ``traj`` as a TUM file, atomically (a temporary file in the same directory, then a rename)."""
    write_text(path, format_tum(traj))


def format_tum(traj: Trajectory) -> str:
    """The text of a TUM file of ``traj``: a layout comment, then one pose a line, numbers exact."""
    values = np.column_stack([traj.t, traj.xyz, traj.quat[:, [1, 2, 3, 0]]])
    return f"# {LAYOUT}\n" + format_rows(values)
