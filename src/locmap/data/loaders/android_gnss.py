"""Google Smartphone Decimeter Challenge logs of 2022 onwards: ``device_gnss.csv`` and ``ground_truth.csv``.

A folder holds ``<PREFIX>device_gnss.csv`` with ``<PREFIX>ground_truth.csv`` (PREFIX may be empty, as in the
challenge's own trace folders; a folder with several needs ``name``, the prefix). ``device_gnss.csv`` has one
row per signal and epoch: Android's raw fields plus the hosts' satellite states and corrections. The loader
gives stream ``pseudoranges``, one event per epoch at t [GPS seconds, ``locmap.data.formats.gnss_time``:
``utcTimeMillis`` is UNIX milliseconds on UTC, converted with the leap seconds;
``ArrivalTimeNanosSinceGpsEpoch`` agrees to its rounding], with ragged fields per signal:

``pseudorange`` [m] corrected as RawPseudorangeMeters + SvClockBiasMeters - IsrbMeters -
IonosphericDelayMeters - TroposphericDelayMeters (the satellite clock, the inter-signal range bias to GPS L1
C/A, the atmosphere), so that one receiver clock serves every constellation and signal; ``sigma``
RawPseudorangeUncertaintyMeters; ``sat_xyz`` (K, 3) [m ECEF at transmission]; ``svid``, ``constellation``
(Android's ConstellationType: 1 GPS, 3 GLONASS, 4 QZSS, 5 BeiDou, 6 Galileo) and ``signal`` (index into
``metadata["signal_types"]``, e.g. ``GPS_L1_CA``, ``GPS_L5_Q``): a satellite's signals stay apart; and as
logged ``raw_pseudorange``, ``sat_clock_bias``, ``isrb``, ``iono``, ``tropo`` [m], ``cn0`` [dB-Hz],
``elevation`` [rad], ``pseudorange_rate`` [m/s] with its ``rate_sigma`` [m/s], ``sat_velocity`` (K, 3) [m/s],
``sat_clock_drift`` [m/s]. Per epoch, field ``phone_xyz`` (N, 3) is the phone's own weighted least-squares fix
(``WlsPosition*EcefMeters``).

Rows without a pseudorange, satellite position or correction (signals the hosts did not process, such as
an unknown SignalType) are dropped and counted in ``metadata["rows_dropped"]``. Ground truth
(``LatitudeDegrees``, ``LongitudeDegrees``, ``AltitudeMeters`` at ``UnixTimeMillis``) has its height above
the WGS-84 ellipsoid (the challenge's data description; the phone's fix, ellipsoidal too, agrees within
metres while the geoid lies about 32 m below the ellipsoid there) and becomes a Trajectory in the local
ENU frame at its first point, ``metadata["enu_origin"]`` = (lat [rad], lon [rad], h [m]).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import FormatError
from ..formats.gnss_time import unix_millis_to_gps
from ..recording import Recording, Stream
from ..trajectory import Trajectory
from .android_common import chosen_log, paired_names, read_table, truth_in_enu

__all__ = ["GNSS_FILE", "TRUTH_FILE", "android_gnss_names", "load_android_gnss"]

GNSS_FILE = "device_gnss.csv"
TRUTH_FILE = "ground_truth.csv"
_XYZ = ("X", "Y", "Z")
_NEEDED = (
    ["utcTimeMillis", "Svid", "ConstellationType", "RawPseudorangeMeters", "RawPseudorangeUncertaintyMeters"]
    + [f"SvPosition{a}EcefMeters" for a in _XYZ]
    + ["SvClockBiasMeters", "IsrbMeters", "IonosphericDelayMeters", "TroposphericDelayMeters"]
)
_OPTIONAL = (
    ["Cn0DbHz", "SvElevationDegrees", "PseudorangeRateMetersPerSecond", "SvClockDriftMetersPerSecond"]
    + ["PseudorangeRateUncertaintyMetersPerSecond"]
    + [f"SvVelocity{a}EcefMetersPerSecond" for a in _XYZ]
    + [f"WlsPosition{a}EcefMeters" for a in _XYZ]
)
_TRUTH = ["UnixTimeMillis", "LatitudeDegrees", "LongitudeDegrees", "AltitudeMeters"]


def android_gnss_names(folder) -> list[str]:
    """The prefixes of the ``<PREFIX>device_gnss.csv`` files in ``folder`` that have their ground truth."""
    return paired_names(folder, GNSS_FILE, TRUTH_FILE)


def load_android_gnss(folder, name: str | None = None) -> Recording:
    """The Recording of the ``device_gnss.csv`` log with prefix ``name`` (the only one when None)."""
    folder, name = chosen_log(folder, name, GNSS_FILE, TRUTH_FILE, "<PREFIX>")
    path = folder / f"{name}{GNSS_FILE}"
    d, signal_text, lines = _read(path, _NEEDED, _OPTIONAL, text="SignalType")
    keep = np.all(np.isfinite(np.column_stack([d[c] for c in _NEEDED])), axis=1) & (signal_text != "")
    if not np.any(keep):
        raise FormatError(path, None, "no row has a pseudorange, satellite position and corrections")
    bad = keep & ~(d["RawPseudorangeUncertaintyMeters"] > 0.0)
    if np.any(bad):
        raise FormatError(path, int(lines[bad][0]), "RawPseudorangeUncertaintyMeters must be positive")
    d = {k: v[keep] for k, v in d.items()}
    signal_text = signal_text[keep]
    order = np.argsort(d["utcTimeMillis"], kind="stable")
    d = {k: v[order] for k, v in d.items()}
    signal_types, signal = np.unique(signal_text[order], return_inverse=True)
    millis, first, counts = np.unique(d["utcTimeMillis"], return_index=True, return_counts=True)
    pr = (
        d["RawPseudorangeMeters"]
        + d["SvClockBiasMeters"]
        - d["IsrbMeters"]
        - d["IonosphericDelayMeters"]
        - d["TroposphericDelayMeters"]
    )

    def xyz(pattern):
        return np.column_stack([d[pattern.format(a)] for a in _XYZ])

    ragged = {
        "sat_xyz": xyz("SvPosition{}EcefMeters"),
        "pseudorange": pr,
        "sigma": d["RawPseudorangeUncertaintyMeters"],
        "svid": d["Svid"].astype(np.int64),
        "constellation": d["ConstellationType"].astype(np.int64),
        "signal": signal.astype(np.int64),
        "raw_pseudorange": d["RawPseudorangeMeters"],
        "sat_clock_bias": d["SvClockBiasMeters"],
        "isrb": d["IsrbMeters"],
        "iono": d["IonosphericDelayMeters"],
        "tropo": d["TroposphericDelayMeters"],
        "cn0": d["Cn0DbHz"],
        "elevation": np.deg2rad(d["SvElevationDegrees"]),
        "pseudorange_rate": d["PseudorangeRateMetersPerSecond"],
        "rate_sigma": d["PseudorangeRateUncertaintyMetersPerSecond"],
        "sat_velocity": xyz("SvVelocity{}EcefMetersPerSecond"),
        "sat_clock_drift": d["SvClockDriftMetersPerSecond"],
    }
    stream = Stream(
        unix_millis_to_gps(millis),
        {"phone_xyz": xyz("WlsPosition{}EcefMeters")[first]},
        ragged,
        np.concatenate([first, [len(pr)]]),
    )
    truth, origin = _truth(folder / f"{name}{TRUTH_FILE}")
    metadata = {
        "source": "Google Smartphone Decimeter Challenge (device_gnss.csv, 2022 onwards)",
        "log": name,
        "path": str(folder),
        "clock": "seconds of GPS time since 1980-01-06 (utcTimeMillis: UNIX ms on UTC, plus leap seconds)",
        "frame": "ground truth in local ENU at its first point; heights above the WGS-84 ellipsoid",
        "enu_origin": origin,
        "signal_types": [str(s) for s in signal_types],
        "rows_dropped": int(np.sum(~keep)),
        "satellites_per_epoch": [int(c) for c in counts],
        "units": {"pseudorange": "m", "sigma": "m", "sat_xyz": "m ECEF", "elevation": "rad", "cn0": "dB-Hz"},
    }
    return Recording(name.rstrip("_") or folder.name, {"pseudoranges": stream}, None, None, truth, metadata)


def _truth(path: Path) -> tuple[Trajectory, tuple[float, float, float]]:
    g, _, lines = _read(path, _TRUTH, [])
    if not np.all(np.isfinite(np.column_stack([g[c] for c in _TRUTH]))):
        row = int(np.argmax(~np.all(np.isfinite(np.column_stack([g[c] for c in _TRUTH])), axis=1)))
        raise FormatError(path, int(lines[row]), f"{', '.join(_TRUTH)} must be numbers")
    if np.any(np.diff(g["UnixTimeMillis"]) < 0):
        row = int(np.argmax(np.diff(g["UnixTimeMillis"]) < 0)) + 1
        raise FormatError(path, int(lines[row]), "UnixTimeMillis must be non-decreasing")
    lat, lon, h = np.deg2rad(g["LatitudeDegrees"]), np.deg2rad(g["LongitudeDegrees"]), g["AltitudeMeters"]
    return truth_in_enu(unix_millis_to_gps(g["UnixTimeMillis"]), lat, lon, h)


def _read(path: Path, needed: list[str], optional: list[str], text: str | None = None):
    """Numeric columns (NaN where empty; optional ones NaN where absent), one text column, line numbers."""
    header, index, table = read_table(path, needed + ([text] if text else []))
    columns = needed + [c for c in optional if c in index]
    cols = [index[c] for c in columns]
    rows, texts, lines = [], [], []
    for line, row in table:
        if len(row) < len(header):
            raise FormatError(path, line, f"{len(row)} fields, the header has {len(header)}")
        rows.append([_number(path, line, columns[k], row[i]) for k, i in enumerate(cols)])
        texts.append(row[index[text]].strip() if text else "")
        lines.append(line)
    a = np.asarray(rows, dtype=float)
    out = {c: a[:, k] for k, c in enumerate(columns)}
    out.update({c: np.full(len(a), np.nan) for c in optional if c not in out})
    return out, np.asarray(texts), np.asarray(lines)


def _number(path, line, name, cell) -> float:
    cell = cell.strip()
    if not cell:
        return np.nan
    try:
        v = float(cell)
    except ValueError:
        raise FormatError(path, line, f"expected a number for {name}, got {cell!r}") from None
    if np.isinf(v):
        raise FormatError(path, line, f"{name} must be finite, got {cell!r}")
    return v
