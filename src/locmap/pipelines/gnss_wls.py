"""Pipeline ``gnss-wls``: per-epoch GNSS position and receiver clock bias by weighted least squares.

Each epoch of the ``pseudoranges`` stream (corrected pseudoranges, satellite ECEF positions, reported
uncertainties) is solved alone by ``locmap.positioning.multilateration.multilaterate`` with weights
1 / sigma^2 from the reported uncertainties, the Earth-rotation correction and a robust loss; its DOP comes
from ``locmap.positioning.dop``. By default (``sigma_scale=estimated``) the reported uncertainties are
taken as right up to a common factor per epoch, estimated from the residuals (the normalized median
absolute residual, never below 1), and the loss scale is in units of the scaled sigmas: Cauchy at 2.3849,
its 95 %-efficiency constant. Nothing is tuned to a particular log. The estimate is in the local ENU frame
at the first ground-truth point (``metadata["enu_origin"]``; else at the first fix): a ``position3`` Result
in frame ``enu`` about that origin, scored by the runner (horizontal and vertical errors apart). The receiver
clock bias [m] goes to states.npz. Files: ``estimate.csv`` (t, ECEF, geodetic) and ``epochs.csv`` (clock
bias, DOPs, satellites and the sigma scale per epoch).
"""

from __future__ import annotations

import io

import numpy as np

from ..data.recording import Recording
from ..errors import GeometryError, SettingsError
from ..geometry.wgs84 import R_enu_ecef, ecef_to_enu, ecef_to_geodetic
from ..positioning.dop import dop
from ..positioning.multilateration import multilaterate
from .base import Pipeline, Result, Setting, States
from .defaults import LOSS
from .kinds import FLAG, POSITIVE, Choice, Integer

CSV_HEADER = "t,x_ecef,y_ecef,z_ecef,lat_deg,lon_deg,height_m"


def run(rec: Recording, settings: dict, rng: np.random.Generator, progress) -> Result:
    if "pseudoranges" not in rec:
        raise SettingsError(f"recording {rec.name!r} has no pseudoranges stream (an Android GNSS log)")
    loss = None if settings["loss"] == "none" else settings["loss"]
    min_sats = settings["min_satellites"]
    s = rec["pseudoranges"]
    t, fixes, covs, rows = [], [], [], []
    failed = 0
    x0 = np.zeros(4)
    for i in progress(range(len(s)), total=len(s), desc="gnss-wls"):
        row = s.row(i)
        if len(row["pseudorange"]) < min_sats:
            failed += 1
            continue
        try:
            fix = multilaterate(
                row["sat_xyz"],
                row["pseudorange"],
                row["sigma"],
                x0=x0,
                earth_rotation=settings["earth_rotation"],
                loss=loss,
                loss_scale=settings["loss_scale"],
                estimate_scale=settings["sigma_scale"] == "estimated",
            )
            d = dop(row["sat_xyz"], fix.x[:3])
        except GeometryError:
            failed += 1
            continue
        x0 = fix.x
        t.append(s.t[i])
        fixes.append(fix.x)
        covs.append(fix.cov)
        rows.append(
            (fix.x[3], d.gdop, d.pdop, d.hdop, d.vdop, d.tdop, len(row["pseudorange"]), fix.sigma_scale)
        )
    if not fixes:
        raise SettingsError(f"recording {rec.name!r}: no epoch could be solved")
    t, x, P = np.asarray(t), np.asarray(fixes), np.asarray(covs)
    lat, lon, h = ecef_to_geodetic(x[:, :3])
    origin = rec.metadata.get("enu_origin") or (float(lat[0]), float(lon[0]), float(h[0]))
    enu = ecef_to_enu(x[:, :3], *origin)
    R = R_enu_ecef(origin[0], origin[1])
    cov_enu = R @ P[:, :3, :3] @ R.T
    epochs = np.column_stack([t, np.asarray(rows)])
    files = {
        "estimate.csv": _csv(CSV_HEADER, np.column_stack([t, x[:, :3], np.rad2deg(lat), np.rad2deg(lon), h])),
        "epochs.csv": _csv("t,clock_bias_m,gdop,pdop,hdop,vdop,tdop,satellites,sigma_scale", epochs),
    }
    extra = {
        "clock_bias_m_mean": float(np.mean(x[:, 3])),
        "hdop_mean": float(np.mean(epochs[:, 4])),
        "pdop_mean": float(np.mean(epochs[:, 3])),
        "sigma_scale_mean": float(np.mean(epochs[:, 8])),
    }
    counters = {
        "epochs": len(s),
        "epochs_solved": len(t),
        "epochs_failed": failed,
        "pseudoranges_used": int(np.sum(epochs[:, 7])),
    }
    return Result(
        t,
        enu,
        cov_enu,
        ("x", "y", "z"),
        frame="enu",
        origin={
            "lat_deg": float(np.rad2deg(origin[0])),
            "lon_deg": float(np.rad2deg(origin[1])),
            "height_m": float(origin[2]),
        },
        states=States(t, x[:, 3:4], ("clock_bias",), ("m",)),
        counters=counters,
        files=files,
        extra_metrics=extra,
    )


def _csv(header: str, values: np.ndarray, delimiter: str = ",") -> bytes:
    buf = io.StringIO()
    np.savetxt(
        buf,
        values,
        fmt="%.9f",
        delimiter=delimiter,
        header=header,
        comments="",
    )
    return buf.getvalue().encode()


PIPELINE = Pipeline(
    "gnss-wls",
    "GNSS position and clock bias per epoch by weighted least squares on corrected pseudoranges",
    settings=(
        Setting("loss", "cauchy", "", "robust loss on the whitened residuals: none, huber or cauchy", LOSS),
        Setting(
            "loss_scale",
            2.3849,
            "sigma",
            "where the robust loss starts to downweight, in (scaled) sigmas",
            POSITIVE,
        ),
        Setting(
            "sigma_scale",
            "estimated",
            "",
            "estimated: scale the reported sigmas per epoch by the residuals' robust spread (>= 1); reported",
            Choice("estimated", "reported"),
        ),
        Setting(
            "earth_rotation",
            True,
            "",
            "rotate satellites by the Earth's turn during the signal's flight",
            FLAG,
        ),
        Setting("min_satellites", 5, "", "epochs with fewer pseudoranges are skipped", Integer(ge=4)),
    ),
    run=run,
)
