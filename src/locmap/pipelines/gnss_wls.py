"""Pipeline ``gnss-wls``: GNSS position and receiver clock bias per epoch by weighted least squares.

Each epoch of the ``pseudoranges`` stream (corrected pseudoranges, satellite ECEF positions, reported
uncertainties) is solved alone by ``locmap.positioning.multilateration.multilaterate`` with weights
1 / sigma^2 from the reported uncertainties and the Earth-rotation correction; its DOP comes from
``locmap.positioning.dop``. The robust loss is for epochs with outliers: by default
(``robust_when=test-fails``) the plain weighted fit is kept where its whitened residuals pass the chi-square
test (SSE below the chi-square(M - 4) quantile at 1 - ``p_fa``, as RAIM detects a fault), and refitted with
the loss where they fail. On data the reported sigmas describe, a robust loss only costs efficiency (Cauchy at
2.3849 keeps 95 % under Gaussian noise): android2023's five epochs pass (p 0.2 to 0.66) and keep plain WLS,
3.25 m horizontal against 3.62 m with the loss everywhere, a difference within the fix's own 1.9 m
horizontal sigma; android2021's fail on six of seven epochs (a GLONASS pseudorange 5 sigma off) and take the
loss. For the loss fit
(``sigma_scale=estimated``) the reported uncertainties are taken as right up to a common factor per epoch,
estimated from the residuals (the normalized median absolute residual, never below 1), and the loss scale is
in units of the scaled sigmas: Cauchy at 2.3849, its 95 %-efficiency constant.

Where the log has pseudorange rates (``device_gnss.csv``), the default ``smoother=doppler`` then smooths the
fixes over the epochs (``locmap.positioning.doppler``): each solved epoch's velocity from its rates (reported
rate sigmas scaled by their residuals, Cauchy loss), a Kalman filter and RTS smoother on the positions with
the trapezoid of the velocities as motion and ``rate_q`` for what it misses; the fixes' independent errors
average out. android2023 (static): 2.96 m horizontal against the phone's own WLS fix's 3.25 m (per epoch
3.249 m); the result moves by under 0.01 m for rate_q from 1e-4 to 0.1 m^2/s. android2021's derived file has
no rates and keeps its per-epoch fixes (1.96 m). Nothing is tuned to a particular log. The estimate is in the
local ENU frame at the first ground-truth point (``metadata["enu_origin"]``; else at the first fix): a
``position3`` Result in frame ``enu`` about that origin, scored by the runner (horizontal and vertical errors
apart). The receiver clock bias [m] goes to states.npz. Files: ``estimate.csv`` (t, ECEF, geodetic) and
``epochs.csv`` (clock bias, DOPs, satellites, the sigma scale and whether the loss was applied, per epoch).
"""

from __future__ import annotations

import numpy as np
from scipy.stats import chi2

from ..data.recording import Recording
from ..errors import GeometryError, SettingsError
from ..positioning.dop import dop
from ..positioning.doppler import doppler_velocity, velocity_smoothed
from ..positioning.multilateration import multilaterate
from ..positioning.spp import earth_rotated
from .base import Pipeline, Result, Setting, States
from .defaults import LOSS
from .gnss_common import csv_bytes, enu_result
from .kinds import FLAG, POSITIVE, Choice, Integer, Number

EPOCHS_HEADER = "t,clock_bias_m,gdop,pdop,hdop,vdop,tdop,satellites,sigma_scale,robust"


def run(rec: Recording, settings: dict, rng: np.random.Generator, progress) -> Result:
    if "pseudoranges" not in rec:
        raise SettingsError(f"recording {rec.name!r} has no pseudoranges stream (an Android GNSS log)")
    s = rec["pseudoranges"]
    t, x, P, epochs, failed = _solve_epochs(s, settings, progress)
    if not len(t):
        raise SettingsError(f"recording {rec.name!r}: no epoch could be solved")
    xyz, cov, smoothed = x[:, :3], P[:, :3, :3], 0
    if settings["smoother"] == "doppler" and "pseudorange_rate" in s.ragged and len(t) > 1:
        v, V = _velocities(s, np.searchsorted(s.t, t), xyz)
        smoothed = int(np.sum(np.isfinite(v[:, 0])))
        if smoothed > 1:
            xyz, cov = velocity_smoothed(t, xyz, cov, v, V, settings["rate_q"])
    return enu_result(
        rec,
        t,
        xyz,
        cov,
        States(t, x[:, 3:4], ("clock_bias",), ("m",)),
        files={"epochs.csv": csv_bytes(EPOCHS_HEADER, epochs)},
        counters={
            "epochs": len(s),
            "epochs_solved": len(t),
            "epochs_failed": failed,
            "epochs_robust": int(epochs[:, 9].sum()),
            "pseudoranges_used": int(np.sum(epochs[:, 7])),
            "epochs_with_velocity": smoothed,
        },
        extra_metrics={
            "clock_bias_m_mean": float(np.mean(x[:, 3])),
            "hdop_mean": float(np.mean(epochs[:, 4])),
            "pdop_mean": float(np.mean(epochs[:, 3])),
            "sigma_scale_mean": float(np.mean(epochs[:, 8])),
        },
    )


def _solve_epochs(s, settings: dict, progress):
    """Each epoch of the pseudorange stream ``s`` solved alone, warm-started from the last fix: (times,
    states [x y z clock] (K, 4), covariances (K, 4, 4), the epochs.csv rows, the count of epochs that could
    not be solved)."""
    loss = None if settings["loss"] == "none" else settings["loss"]
    t, fixes, covs, rows = [], [], [], []
    failed, x0 = 0, np.zeros(4)
    for i in progress(range(len(s)), total=len(s), desc="gnss-wls"):
        row = s.row(i)
        if len(row["pseudorange"]) < settings["min_satellites"]:
            failed += 1
            continue
        try:
            fix, robust = _fit(row, x0, loss, settings)
            d = dop(row["sat_xyz"], fix.x[:3])
        except GeometryError:
            failed += 1
            continue
        x0 = fix.x
        t.append(s.t[i])
        fixes.append(fix.x)
        covs.append(fix.cov)
        m = len(row["pseudorange"])
        rows.append((fix.x[3], d.gdop, d.pdop, d.hdop, d.vdop, d.tdop, m, fix.sigma_scale, robust))
    t = np.asarray(t)
    epochs = np.column_stack([t, np.asarray(rows, dtype=float).reshape(len(t), 9)])
    return t, np.asarray(fixes).reshape(-1, 4), np.asarray(covs).reshape(-1, 4, 4), epochs, failed


def _velocities(s, index, xyz):
    """Doppler velocities ``(K, 3)`` and covariances ``(K, 3, 3)`` [m/s ECEF] at the solved epochs ``index``
    of stream ``s`` from their fixes ``xyz``; NaN where fewer than 5 rates with sigmas are logged."""
    v, V = np.full((len(index), 3), np.nan), np.full((len(index), 3, 3), np.nan)
    for j, i in enumerate(index):
        row = s.row(i)
        rate = row["pseudorange_rate"] + row["sat_clock_drift"]
        sig = row.get("rate_sigma", np.full(len(rate), np.nan))
        ok = np.isfinite(rate) & (sig > 0.0) & np.all(np.isfinite(row["sat_velocity"]), axis=1)
        if ok.sum() < 5:
            continue
        sat = earth_rotated(row["sat_xyz"][ok], xyz[j])
        try:
            f = doppler_velocity(xyz[j], sat, row["sat_velocity"][ok], rate[ok], sig[ok])
        except GeometryError:
            continue
        v[j], V[j] = f.x[:3], f.cov[:3, :3]
    return v, V


def _fit(row, x0, loss, settings):
    """The epoch's fix and whether the robust loss was applied (module docstring)."""
    common = dict(x0=x0, earth_rotation=settings["earth_rotation"])
    sat, rho, sigma = row["sat_xyz"], row["pseudorange"], row["sigma"]
    if loss is not None and settings["robust_when"] == "test-fails":
        plain = multilaterate(sat, rho, sigma, **common)
        sse = float(np.sum((plain.residuals / sigma) ** 2))
        if len(rho) <= 4 or sse <= chi2.ppf(1.0 - settings["p_fa"], len(rho) - 4):
            return plain, False
    fix = multilaterate(
        sat,
        rho,
        sigma,
        **common,
        loss=loss,
        loss_scale=settings["loss_scale"],
        estimate_scale=settings["sigma_scale"] == "estimated",
    )
    return fix, loss is not None


PIPELINE = Pipeline(
    "gnss-wls",
    "GNSS position and clock bias per epoch by weighted least squares on corrected pseudoranges",
    settings=(
        Setting("loss", "cauchy", "", "robust loss on the whitened residuals: none, huber or cauchy", LOSS),
        Setting(
            "robust_when",
            "test-fails",
            "",
            "test-fails: the loss only where plain WLS fails the chi-square residual test; always",
            Choice("test-fails", "always"),
        ),
        Setting("p_fa", 1e-3, "", "false-alarm probability of that test", Number(gt=0, lt=1)),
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
        Setting(
            "smoother",
            "doppler",
            "",
            "doppler: smooth the fixes over epochs with the Doppler velocities where rates are logged; none",
            Choice("doppler", "none"),
        ),
        Setting("rate_q", 0.01, "m^2/s", "the smoother's position noise beyond the velocities'", POSITIVE),
    ),
    run=run,
)
