"""ACFR Victoria Park (Guivant and Nebot, IEEE Trans. Robotics and Automation 17(3), 2001): a car among trees.

Files of a Victoria Park folder (MATLAB .mat, read with ``scipy.io.loadmat``):

- ``aa3_dr.mat``: ``time`` [ms], ``speed`` [m/s] at the rear-axle encoder, ``steering`` [rad] -> stream
  ``speed_steering``.
- ``aa3_gpsx.mat`` (optional): ``timeGps`` [ms], ``Lo_m``, ``La_m`` [m] -> stream ``gnss`` with
  ``xyz`` = (Lo_m, La_m, 0): east and north in the GPS's local metric frame, not the car's start frame (align
  before comparing); the receiver drops out and jumps in places.
- ``VictoriaParkSinSincronizar.mat``: ``TLsr`` (laser times [s]) and ``zt`` (per scan a 3 x K array: range
  [m], bearing [rad] in [0, pi] from the laser's right, tree diameter [m]) -> stream ``detections``, ragged
  fields ``range``, ``bearing``, ``diameter``, with ``bearing`` shifted by -pi/2 so that 0 is the laser's
  forward axis and positive is to the left, in [-pi/2, pi/2]. A scan without trees is an event with none.
- ``info.txt``: the car constants a, b, H, L [m] -> ``metadata["car"]``. The drawing they refer to is not
  shipped. L is the wheelbase and H the rear-axle encoder's lateral offset from the centre line; the laser
  sits a = 0.95 m ahead of the front axle, L + a = 3.78 m ahead of the rear axle, and b = 0.5 m to the left.
  That is what the data show: over the first 300 s, EKF-SLAM with the laser at (L + a, b) keeps all 935
  GPS fixes within 10 m of its aligned path (RMSE 4.3 m), while (a, b) read as offsets from the rear axle
  loses 564 of them beyond 10 m, starts 60% more landmarks and leaves four times as many tree readings
  ambiguous (``locmap.pipelines.ekf_slam.laser_offset``).

A NaN or an infinity in any variable read is a FormatError naming the file, the variable and the (1-based)
index, e.g. ``zt{5}(1, 2)``.

One clock: the dead-reckoning and GPS times are milliseconds and the laser times seconds of the same clock
(``VictoriaParkSinSincronizar.mat`` carries the dead-reckoning times again, in seconds, equal to ``time /
1000``); the loader puts every stream in seconds on that clock.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ...errors import FormatError, SettingsError
from ..recording import Recording, Stream
from .matfile import check_finite, load_mat

__all__ = [
    "CAR_CONSTANTS",
    "DEAD_RECKONING",
    "DETECTIONS",
    "GPS",
    "INFO",
    "is_victoria_park_folder",
    "load_victoria_park",
]

DEAD_RECKONING = "aa3_dr.mat"
GPS = "aa3_gpsx.mat"
DETECTIONS = "VictoriaParkSinSincronizar.mat"
INFO = "info.txt"
CAR_CONSTANTS = ("a", "b", "H", "L")


def load_victoria_park(folder) -> Recording:
    """The Victoria Park run in ``folder`` as one Recording (streams, frames and clock: module docstring)."""
    folder = Path(folder)
    for name in (DEAD_RECKONING, DETECTIONS):
        if not (folder / name).is_file():
            raise SettingsError(f"{folder}: not a Victoria Park folder (no {name})")
    dr = load_mat(folder / DEAD_RECKONING, ("time", "speed", "steering"))
    t = _column(folder / DEAD_RECKONING, dr, "time") / 1000.0
    speed = _column(folder / DEAD_RECKONING, dr, "speed", len(t))
    steering = _column(folder / DEAD_RECKONING, dr, "steering", len(t))
    streams = {"speed_steering": _stream(folder / DEAD_RECKONING, t, {"speed": speed, "steering": steering})}
    if (folder / GPS).is_file():
        gps = load_mat(folder / GPS, ("timeGps", "Lo_m", "La_m"))
        tg = _column(folder / GPS, gps, "timeGps") / 1000.0
        east = _column(folder / GPS, gps, "Lo_m", len(tg))
        north = _column(folder / GPS, gps, "La_m", len(tg))
        streams["gnss"] = _stream(
            folder / GPS, tg, {"xyz": np.column_stack([east, north, np.zeros_like(tg)])}
        )
    streams["detections"] = _detections(folder / DETECTIONS)
    metadata = {
        "platform": "victoria_park",
        "source": "ACFR Victoria Park",
        "path": str(folder),
        "clock": "seconds of the car's clock (the .mat files' milliseconds / 1000)",
        "car": _car_constants(folder / INFO),
        "car_constants": "L wheelbase, H encoder offset from the centre line, a, b laser offsets [m]",
        "gnss_frame": "GPS local frame: x east (Lo_m), y north (La_m), z = 0 [m]; not the start frame",
        "detections_bearing": "laser frame, 0 forward, counter-clockwise, = file bearing - pi/2",
        "units": {"speed": "m/s", "steering": "rad", "range": "m", "bearing": "rad", "diameter": "m"},
    }
    return Recording("victoria_park", streams, None, None, None, metadata)


def is_victoria_park_folder(path) -> bool:
    """Whether ``path`` is a folder holding the Victoria Park files."""
    path = Path(path)
    return path.is_dir() and (path / DEAD_RECKONING).is_file() and (path / DETECTIONS).is_file()


def _detections(path: Path) -> Stream:
    m = load_mat(path, ("TLsr", "zt"))
    t = _column(path, m, "TLsr")
    zt = np.asarray(m["zt"]).ravel()
    if zt.dtype != object or len(zt) != len(t):
        raise FormatError(path, None, f"zt must be a cell array of {len(t)} scans, got shape {m['zt'].shape}")
    scans = []
    for i, z in enumerate(zt):
        z = np.asarray(z, dtype=float) if np.size(z) else np.empty((3, 0))
        if z.ndim != 2 or z.shape[0] != 3:
            raise FormatError(path, None, f"zt scan {i + 1} must be a 3 x K array, got shape {z.shape}")
        check_finite(path, f"zt{{{i + 1}}}", z)
        scans.append(z)
    counts = np.array([z.shape[1] for z in scans], dtype=np.int64)
    rows = np.concatenate(scans, axis=1) if scans else np.empty((3, 0))
    ragged = {"range": rows[0], "bearing": rows[1] - np.pi / 2, "diameter": rows[2]}
    return _stream(path, t, {}, ragged, np.concatenate([[0], np.cumsum(counts)]))


def _car_constants(path: Path) -> dict[str, float]:
    """a, b, H, L [m] from ``info.txt`` lines like ``a  : 0.95 m``."""
    if not path.is_file():
        raise SettingsError(
            f"{path.parent}: not a Victoria Park folder (no {path.name} with the car constants)"
        )
    text = path.read_text(errors="replace")
    out = {}
    for name in CAR_CONSTANTS:
        m = re.search(rf"^\s*{name}\s*:\s*([-+0-9.eE]+)\s*m\b", text, re.MULTILINE)
        if m is None:
            raise FormatError(path, None, f"no line '{name} : <value> m' with the car constant {name}")
        out[name] = float(m.group(1))
    return out


def _column(path: Path, m: dict, name: str, n: int | None = None) -> np.ndarray:
    a = np.asarray(m[name])
    if a.dtype.kind not in "iuf" or a.ndim != 2 or min(a.shape) > 1:
        raise FormatError(path, None, f"{name} must be a numeric vector, got {a.dtype} of shape {a.shape}")
    check_finite(path, name, a)
    a = a.ravel().astype(float)
    if n is not None and len(a) != n:
        raise FormatError(path, None, f"{name} must have {n} entries, got {len(a)}")
    return a


def _stream(path: Path, t: np.ndarray, fields: dict, ragged=None, offsets=None) -> Stream:
    if np.any(np.diff(t) < 0):  # finite: checked by _column
        raise FormatError(path, None, "times must be non-decreasing")
    return Stream(t, fields, ragged or {}, offsets)
