"""The MINES ParisTech robot log (CoreSLAM's exp1.dat): wheel encoder ticks and Hokuyo URG-04LX scans.

One scan a line, 707 whitespace-separated numbers (the shipped file has exactly that on each of its 756 lines,
with a trailing space): column 1 the time [us], columns 3 and 4 the left and right wheel encoder counts
(cumulative; degrees of wheel rotation = ticks * 180 / 2000, so 4000 ticks a revolution), columns 25 to 707
683 ranges [mm] over 240 degrees. The other columns (some with decimals) are undocumented and not read.

Streams: ``ticks`` with ``left``, ``right`` (int64 cumulative counts); ``scans`` with ``angle_min`` = -120
deg, ``angle_increment`` = 240 deg / 682, ragged ``ranges`` [m]. The dataset gives only the 240 degrees: the
beams are taken evenly spread from -120 deg to +120 deg, counterclockwise (the URG-04LX's own step, 360 / 1024
deg, is 0.1 % smaller). The URG reports failed readings as codes: ranges of 0 (no echo; at least the first 51
beams of every scan) and below 20 mm (``metadata["range_min_m"]``) are not distances.

Robot constants (metadata): wheel radius 0.077 m, half axle 0.165 m (wheel base 0.33 m), 4000 ticks per wheel
revolution. No ground truth.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import FormatError
from ..formats._text import floats, read_lines
from ..recording import Recording, Stream

__all__ = [
    "BEAMS",
    "COLUMNS",
    "FIELD_OF_VIEW",
    "HALF_AXLE",
    "TICKS_PER_REVOLUTION",
    "WHEEL_RADIUS",
    "load_mines",
]

COLUMNS = 707
BEAMS = 683
FIELD_OF_VIEW = np.deg2rad(240.0)
TICKS_PER_REVOLUTION = 4000
WHEEL_RADIUS = 0.077
HALF_AXLE = 0.165


def load_mines(path) -> Recording:
    """Read a MINES log (plain or gzip) into a Recording (see the module docstring)."""
    lines = read_lines(path)
    if not lines:
        raise FormatError(path, None, "no data line")
    for number, tokens in lines:
        if len(tokens) != COLUMNS:
            raise FormatError(
                path, number, f"expected {COLUMNS} columns (24 + {BEAMS} ranges), got {len(tokens)}"
            )
    a = floats(path, lines, "MINES")
    used = a[:, [0, 2, 3]]
    bad = np.flatnonzero(np.any((used != np.round(used)) | (used < 0) | (used > 2.0**53), axis=1))
    if len(bad):
        raise FormatError(
            path, lines[bad[0]][0], "time and encoder counts (columns 1, 3, 4) must be whole numbers"
        )
    t = a[:, 0] * 1e-6
    back = np.flatnonzero(np.diff(t) < 0)
    if len(back):
        raise FormatError(path, lines[back[0] + 1][0], "time goes backwards")
    ranges = a[:, 24:]
    if np.any(ranges < 0):
        raise FormatError(
            path, lines[int(np.flatnonzero(np.any(ranges < 0, axis=1))[0])][0], "negative range"
        )
    n = len(lines)
    ticks = Stream(t, {"left": used[:, 1].astype(np.int64), "right": used[:, 2].astype(np.int64)})
    scans = Stream(
        t,
        {
            "angle_min": np.full(n, -FIELD_OF_VIEW / 2),
            "angle_increment": np.full(n, FIELD_OF_VIEW / (BEAMS - 1)),
        },
        {"ranges": ranges.ravel() * 1e-3},
        np.arange(n + 1, dtype=np.int64) * BEAMS,
    )
    name = Path(path).name.removesuffix(".gz").removesuffix(".dat")
    metadata = {
        "name": name,
        "source": f"MINES ParisTech log {Path(path).name} (Steux and El Hamzaoui, CoreSLAM, ICARCV 2010)",
        "units": {"ranges": "m", "angles": "rad", "time": "s", "ticks": "counts"},
        "wheel_radius_m": WHEEL_RADIUS,
        "half_axle_m": HALF_AXLE,
        "wheel_base_m": 2 * HALF_AXLE,
        "ticks_per_revolution": TICKS_PER_REVOLUTION,
        "laser": "Hokuyo URG-04LX",
        "laser_fov_rad": FIELD_OF_VIEW,
        "laser_beams": BEAMS,
        "range_min_m": 0.02,
    }
    return Recording(name, {"ticks": ticks, "scans": scans}, metadata=metadata)
