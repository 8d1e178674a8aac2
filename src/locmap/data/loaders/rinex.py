"""A RINEX observation file with its GPS navigation file, as a Recording with the station as static truth.

A folder holds RINEX observation and navigation files, recognized by their first header line (RINEX VERSION /
TYPE, file type ``O`` or ``N``). An observation file pairs with the navigation file of the same name but the
type letter (RINEX 2: ``07590920.05o`` with ``07590920.05n``; RINEX 3: ``..._MO.rnx`` with ``..._GN.rnx``),
else with the folder's only navigation file; a folder with several observation files needs ``name``, the
file's name. A path to an observation file works too.

Stream ``observations``: one event per epoch at t [GPS seconds on the receiver's clock,
``locmap.data.formats.gnss_time``], with ragged fields per satellite: ``svid``, ``constellation`` (Android's
ConstellationType numbers, as the Android loaders: 1 GPS, 2 SBAS, 3 GLONASS, 4 QZSS, 5 BeiDou, 6 Galileo,
7 IRNSS), every observation code of the file by its RINEX name (``C1``, ``P2``, ``L1`` in RINEX 2;
``C1C`` ... in RINEX 3: code [m], phase [cycles], Doppler [Hz], signal strength; NaN where absent) and, per
phase code, ``lli_<code>`` its loss-of-lock indicator (bit 0: cycle slip possible). Per epoch, field
``clock_offset`` [s] (NaN where the file gives none). ``metadata["ephemerides"]`` holds the GPS
broadcast records (``locmap.data.formats.rinex.NAV_FIELDS`` -> lists, one entry per record) and
``metadata["ion_alpha"]``, ``["ion_beta"]`` the Klobuchar coefficients (None when absent): they live in the
metadata, not in a stream, so that every excerpt keeps the ephemerides fitted hours before its first epoch.

Ground truth: the station is static at the header's APPROX POSITION XYZ (the marker; for GEONET files the
network's published coordinate, so a surveyed value, not a receiver's guess) plus the ANTENNA: DELTA H/E/N
offsets (up, east, north) to the antenna reference point. It becomes a Trajectory at every epoch in the local
ENU frame about the marker, whose geodetic coordinates (WGS-84; ellipsoidal height) are
``metadata["enu_origin"]`` = (lat [rad], lon [rad], h [m]). A file whose APPROX POSITION is missing or zero
has no ground truth.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import FormatError, SettingsError
from ...geometry.wgs84 import ecef_to_geodetic
from ..formats.rinex import NAV_FIELDS, read_navigation, read_observations
from ..recording import Recording, Stream
from ..trajectory import Trajectory
from ._choice import choose

__all__ = ["is_rinex_observation", "load_rinex", "rinex_files", "rinex_names"]

CONSTELLATIONS = {"G": 1, "S": 2, "R": 3, "J": 4, "C": 5, "E": 6, "I": 7}
_TYPE_COLUMN = 20  # RINEX VERSION / TYPE: the file type letter (2.10 and 3.04, column 21)


def rinex_files(folder) -> tuple[list[Path], list[Path]]:
    """The observation and the navigation files of ``folder``, by their first header line (sorted names)."""
    folder = Path(folder)
    obs, nav = [], []
    if not folder.is_dir():
        return obs, nav
    for p in sorted(folder.iterdir()):
        kind = _file_type(p)
        if kind == "O":
            obs.append(p)
        elif kind == "N":
            nav.append(p)
    return obs, nav


def rinex_names(folder) -> list[str]:
    """The names of the observation files of ``folder`` that have a navigation file to pair with."""
    obs, nav = rinex_files(folder)
    return [p.name for p in obs if _pair(p, nav) is not None]


def is_rinex_observation(path) -> bool:
    """Whether ``path`` is a file whose first line says RINEX observation data."""
    return Path(path).is_file() and _file_type(Path(path)) == "O"


def load_rinex(path, name: str | None = None) -> Recording:
    """The Recording of the observation file ``name`` of folder ``path`` (the only one when None), or of the
    observation file ``path`` itself, with its navigation file (module docstring)."""
    path = Path(path)
    if path.is_file():
        folder, name = path.parent, path.name
        obs_files, nav_files = rinex_files(folder)
        if path not in obs_files:
            raise FormatError(path, 1, "not a RINEX observation file (RINEX VERSION / TYPE 'O')")
    else:
        folder = path
        obs_files, nav_files = rinex_files(folder)
        empty = "no RINEX observation file with a navigation file to pair with"
        name = choose(folder, rinex_names(folder), name, "observation file", empty)
    obs_path = folder / name
    nav_path = _pair(obs_path, nav_files)
    if nav_path is None:
        raise SettingsError(f"{obs_path}: no RINEX navigation file beside it to pair with")
    obs = read_observations(obs_path)
    nav = read_navigation(nav_path)
    n, k = obs.obs[next(iter(obs.obs))].shape
    present = np.zeros((n, k), dtype=bool)
    for values in obs.obs.values():
        present |= np.isfinite(values)
    epoch, sat = np.nonzero(present)  # row-major: epochs in order, satellites in file order within each
    offsets = np.concatenate([[0], np.cumsum(np.bincount(epoch, minlength=n))])
    systems = obs.system()
    unknown = sorted(set(systems) - set(CONSTELLATIONS))
    if unknown:
        raise FormatError(obs_path, None, f"unknown satellite system letter(s) {', '.join(unknown)}")
    ragged = {
        "svid": obs.prn()[sat].astype(np.int64),
        "constellation": np.array([CONSTELLATIONS[s] for s in systems], dtype=np.int64)[sat],
    }
    for code, values in obs.obs.items():
        ragged[code] = values[epoch, sat]
        if code.startswith("L"):
            ragged[f"lli_{code}"] = obs.lli[code][epoch, sat].astype(np.int64)
    stream = Stream(obs.t, {"clock_offset": obs.clock_offset}, ragged, offsets)
    truth, origin = _truth(obs)
    metadata = {
        "source": "RINEX observation and GPS navigation files",
        "observation_file": str(obs_path),
        "navigation_file": str(nav_path),
        "rinex_version": obs.version,
        "marker": obs.marker,
        "clock": "seconds of GPS time since 1980-01-06 (the receiver's clock)",
        "frame": "ground truth: the header's station (APPROX POSITION XYZ + antenna offsets), static, "
        "in local ENU about the marker; heights above the WGS-84 ellipsoid",
        "codes": {s: list(c) for s, c in obs.codes.items()},
        "interval_s": obs.interval,
        "approx_xyz": obs.approx_xyz.tolist(),
        "antenna_hen": obs.antenna_hen.tolist(),
        "ephemerides": {f: nav.records[f].tolist() for f in NAV_FIELDS},
        "ion_alpha": None if nav.ion_alpha is None else nav.ion_alpha.tolist(),
        "ion_beta": None if nav.ion_beta is None else nav.ion_beta.tolist(),
        "units": {"C*/P*": "m", "L*": "cycles", "D*": "Hz", "clock_offset": "s"},
    }
    if origin is not None:
        metadata["enu_origin"] = origin
    return Recording(obs.marker or obs_path.stem, {"observations": stream}, None, None, truth, metadata)


def _truth(obs) -> tuple[Trajectory | None, tuple[float, float, float] | None]:
    xyz = np.asarray(obs.approx_xyz, dtype=float)
    if not np.all(np.isfinite(xyz)) or np.linalg.norm(xyz) < 1e6:
        return None, None
    lat, lon, h = ecef_to_geodetic(xyz)
    up, east, north = obs.antenna_hen
    n = len(obs.t)
    enu = np.tile([east, north, up], (n, 1))
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    return Trajectory(obs.t, enu, quat), (float(lat), float(lon), float(h))


def _pair(obs_path: Path, nav_files: list[Path]) -> Path | None:
    """The navigation file named as ``obs_path`` but its type letter, else the only one."""
    name = obs_path.name
    candidates = set()
    if len(name) >= 1 and name[-1] in "oO":
        candidates |= {name[:-1] + c for c in "nNpP"}  # RINEX 2: .yyo -> .yyn (.yyp: mixed)
    if "_MO." in name:
        candidates |= {name.replace("_MO.", f"_{s}N.") for s in "GMR"}
    for p in nav_files:
        if p.name in candidates:
            return p
    return nav_files[0] if len(nav_files) == 1 else None


def _file_type(path: Path) -> str | None:
    """'O', 'N', ... from a RINEX file's first line, None for anything else (unreadable, not RINEX)."""
    try:
        with open(path, "rb") as f:
            line = f.readline(200).decode("ascii", errors="replace")
    except OSError:
        return None
    if "RINEX VERSION / TYPE" not in line or len(line) <= _TYPE_COLUMN:
        return None
    return line[_TYPE_COLUMN].upper()
