"""KITTI odometry pose files: one pose a line, the 12 numbers of [R | t] (3 x 4) in row-major order.

The files hold no times: they come from a separate file of one time [s] a line, or are the frame index.
"""

from __future__ import annotations

import os

import numpy as np

from ..._checks import as_vector
from ...atomic import write_text
from ...errors import FormatError, InputError
from ..trajectory import Trajectory, rotation_defect
from ._text import format_rows, read_rows

__all__ = ["LAYOUT", "ROTATION_TOL", "read_kitti", "write_kitti"]

LAYOUT = "r11 r12 r13 tx r21 r22 r23 ty r31 r32 r33 tz"
ROTATION_TOL = 1e-3


def read_kitti(path, times=None) -> Trajectory:
    """Read a KITTI pose file into a Trajectory.

    ``times`` is a path to a times file (one time [s] a line, as many as poses), an array of times, or None
    for the frame index 0, 1, 2, ... Raises FormatError naming the file and line for a malformed line or a
    3 x 3 block that is not a rotation to within 1e-3.
    """
    values, lines = read_rows(path, 12, LAYOUT)
    T = values.reshape(-1, 3, 4)
    defect = rotation_defect(T[:, :, :3])
    bad = np.flatnonzero(defect > ROTATION_TOL)
    if bad.size:
        raise FormatError(
            path, int(lines[bad[0]]), f"the 3 x 3 block is not a rotation (defect {defect[bad[0]]:.3g})"
        )
    return Trajectory.from_matrices(_times(times, len(T), path), T, tol=ROTATION_TOL)


def write_kitti(path, traj: Trajectory, times_path=None) -> None:
    """Write ``traj``'s poses as a KITTI file, and its times to ``times_path`` if given; both atomically."""
    write_text(path, format_rows(traj.matrices[:, :3, :].reshape(-1, 12)))
    if times_path is not None:
        write_text(times_path, format_rows(traj.t[:, None]))


def _times(times, n: int, path) -> np.ndarray:
    if times is None:
        return np.arange(n, dtype=float)
    if isinstance(times, str | os.PathLike):
        values, _ = read_rows(times, 1, "t")
        if len(values) != n:
            raise FormatError(times, None, f"holds {len(values)} times but {path} holds {n} poses")
        return values[:, 0]
    t = as_vector(times, "times")
    if t.shape[0] != n:
        raise InputError(f"times has {t.shape[0]} entries but {path} holds {n} poses")
    return t
