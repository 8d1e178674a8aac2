"""What the GNSS pipelines share: a RINEX recording's GPS observations as dense arrays, and the output in ENU.

Every GNSS pipeline estimates in ECEF and reports a ``position3`` Result in the local ENU frame about the
recording's ``metadata["enu_origin"]`` (the ground truth's origin; else the first fix), with ``estimate.csv``
(t, ECEF, geodetic) beside it.
"""

from __future__ import annotations

import io
from dataclasses import dataclass

import numpy as np

from ..data.recording import Recording
from ..errors import SettingsError
from ..geometry.wgs84 import R_enu_ecef, ecef_to_enu, ecef_to_geodetic
from ..positioning.ephemeris import Ephemerides
from .base import Result, States

CSV_HEADER = "t,x_ecef,y_ecef,z_ecef,lat_deg,lon_deg,height_m"
L1_CODES = ("C1C", "C1", "P1", "C1W", "C1P")  # preferred first: C/A, whose clock carries TGD as broadcast
L2_CODES = ("P2", "C2W", "C2P", "C2", "C2L", "C2S", "C2X")
L1_PHASES = ("L1C", "L1", "L1W", "L1P")


@dataclass(frozen=True)
class RinexEpochs:
    """A RINEX recording's GPS satellites ``prn`` ``(K,)`` and per epoch ``t`` ``(N,)`` [GPS s] the L1 code
    ``p1`` and L2 code ``p2`` [m] (None when the file has none), L1 phase ``phase`` [cycles] with its
    ``slip`` flags (LLI bit 0; None without phase), all ``(N, K)`` with NaN where absent; the ephemerides and
    the Klobuchar coefficients (None when the navigation file has none)."""

    t: np.ndarray
    prn: np.ndarray
    p1: np.ndarray
    p2: np.ndarray | None
    phase: np.ndarray | None
    slip: np.ndarray | None
    eph: Ephemerides
    ion_alpha: np.ndarray | None
    ion_beta: np.ndarray | None
    codes: tuple[str, str | None, str | None]


def rinex_epochs(rec: Recording, pipeline: str) -> RinexEpochs:
    """The GPS part of ``rec``'s ``observations`` stream (``locmap.data.loaders.rinex``); the first code of
    ``L1_CODES``, ``L2_CODES`` and ``L1_PHASES`` that the file has is used."""
    if "observations" not in rec or "ephemerides" not in rec.metadata:
        raise SettingsError(f"{pipeline}: recording {rec.name!r} is not a RINEX recording (observations)")
    s = rec["observations"]
    gps = s.ragged["constellation"] == 1
    prn = np.unique(s.ragged["svid"][gps])
    epoch = np.repeat(np.arange(len(s)), np.diff(s.offsets))[gps]
    col = np.searchsorted(prn, s.ragged["svid"][gps])

    def dense(code):
        if code is None:
            return None
        out = np.full((len(s), len(prn)), np.nan)
        out[epoch, col] = s.ragged[code][gps]
        return out

    def first(names):
        return next((c for c in names if c in s.ragged and np.any(np.isfinite(s.ragged[c][gps]))), None)

    c1, c2, l1 = first(L1_CODES), first(L2_CODES), first(L1_PHASES)
    if c1 is None:
        raise SettingsError(f"{pipeline}: recording {rec.name!r} has no GPS L1 code ({', '.join(L1_CODES)})")
    slip = None
    if l1 is not None:
        slip = np.zeros((len(s), len(prn)), dtype=bool)
        slip[epoch, col] = (s.ragged[f"lli_{l1}"][gps] & 1) > 0
    m = rec.metadata
    alpha = None if m.get("ion_alpha") is None else np.asarray(m["ion_alpha"], dtype=float)
    beta = None if m.get("ion_beta") is None else np.asarray(m["ion_beta"], dtype=float)
    eph = Ephemerides.from_records({k: np.asarray(v) for k, v in m["ephemerides"].items()})
    return RinexEpochs(s.t, prn, dense(c1), dense(c2), dense(l1), slip, eph, alpha, beta, (c1, c2, l1))


def enu_result(
    rec: Recording,
    t,
    xyz,
    cov_xyz,
    states: States,
    *,
    files: dict | None = None,
    **fields,
) -> Result:
    """A ``position3`` Result in ENU about ``rec``'s origin (else the first fix) from ECEF positions ``xyz``
    ``(N, 3)`` [m] with covariances ``cov_xyz`` ``(N, 3, 3)``; ``estimate.csv`` added to ``files``."""
    t, xyz, cov = np.asarray(t, float), np.asarray(xyz, float), np.asarray(cov_xyz, float)
    lat, lon, h = ecef_to_geodetic(xyz)
    origin = rec.metadata.get("enu_origin") or (float(lat[0]), float(lon[0]), float(h[0]))
    R = R_enu_ecef(origin[0], origin[1])
    out = dict(files or {})
    out["estimate.csv"] = csv_bytes(
        CSV_HEADER, np.column_stack([t, xyz, np.rad2deg(lat), np.rad2deg(lon), h])
    )
    return Result(
        t,
        ecef_to_enu(xyz, *origin),
        R @ cov @ R.T,
        ("x", "y", "z"),
        frame="enu",
        origin={
            "lat_deg": float(np.rad2deg(origin[0])),
            "lon_deg": float(np.rad2deg(origin[1])),
            "height_m": float(origin[2]),
        },
        states=states,
        files=out,
        **fields,
    )


def csv_bytes(header: str, values: np.ndarray) -> bytes:
    """A CSV file of ``values`` (9 decimals) under one header line."""
    buf = io.StringIO()
    np.savetxt(buf, values, fmt="%.9f", delimiter=",", header=header, comments="")
    return buf.getvalue().encode()
