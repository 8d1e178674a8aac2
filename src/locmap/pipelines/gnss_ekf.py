"""Pipeline ``gnss-ekf``: the GNSS EKF (position, velocity, clock bias and drift) over a recording's epochs.

The filter is ``locmap.positioning.gnss_ekf.gnss_ekf`` (its docstring has the motion and measurement
models). Its measurements per epoch:

- RINEX (stream ``observations``): the L1 code pseudoranges corrected as ``gnss-spp`` corrects them (broadcast
  satellite clocks, Klobuchar ionosphere, Saastamoinen troposphere, the elevation mask), with the sigmas of
  that error model times ``sigma_scale``; the epoch's SPP fix gives the satellites and their corrections.
- Android (stream ``pseudoranges``): the corrected pseudoranges with their reported uncertainties times
  ``sigma_scale`` and, with ``doppler`` where the log has them (not the 2021 derived files), the
  pseudorange rates corrected by the satellite clock drift (rho_dot + SvClockDriftMetersPerSecond =
  e . (v_s - v) + c d) at ``rate_sigma``.

The estimate is a ``position3`` Result in ENU about the truth's origin, scored by the runner; the clock bias
[m] and drift [m/s] and the velocity [m/s, ECEF] go to states.npz. Files: ``estimate.csv`` (t, ECEF,
geodetic) and ``epochs.csv`` (clock bias and drift, speed, measurements and NIS per epoch).
"""

from __future__ import annotations

import numpy as np

from ..data.recording import Recording
from ..errors import GeometryError, SettingsError
from ..positioning.ephemeris import C_LIGHT
from ..positioning.gnss_ekf import gnss_ekf
from ..positioning.spp import spp
from .base import Pipeline, Result, Setting, States
from .gnss_common import csv_bytes, enu_result, rinex_epochs
from .kinds import FLAG, POSITIVE, Number

EPOCHS_HEADER = "t,clock_bias_m,clock_drift_mps,speed_mps,measurements,nis"


def run(rec: Recording, settings: dict, rng: np.random.Generator, progress) -> Result:
    if "observations" in rec:
        t, z = _rinex(rec, settings, progress)
    elif "pseudoranges" in rec:
        t, z = _android(rec, settings)
    else:
        raise SettingsError(
            f"gnss-ekf: recording {rec.name!r} has neither RINEX observations nor pseudoranges"
        )
    if not len(t):
        raise SettingsError(f"gnss-ekf: recording {rec.name!r}: no epoch with 4 usable satellites")
    f = gnss_ekf(
        t,
        z["satellites"],
        z["pseudoranges"],
        z["sigmas"],
        rate_satellites=z.get("rate_satellites"),
        rate_velocities=z.get("rate_velocities"),
        rates=z.get("rates"),
        rate_sigmas=z.get("rate_sigmas"),
        accel_psd=settings["accel_psd"],
        bias_psd=settings["bias_psd"],
        drift_psd=settings["drift_psd"],
    )
    m = f.mean
    speed = np.linalg.norm(m[:, 3:6], axis=1)
    epochs = np.column_stack([t, m[:, 6], m[:, 7], speed, f.dof, f.nis])
    states = States(
        t,
        m[:, 3:8],
        ("vx", "vy", "vz", "clock_bias", "clock_drift"),
        ("m/s", "m/s", "m/s", "m", "m/s"),
    )
    return enu_result(
        rec,
        t,
        m[:, :3],
        f.cov[:, :3, :3],
        states,
        files={"epochs.csv": csv_bytes(EPOCHS_HEADER, epochs)},
        counters={
            "epochs": len(t),
            "measurements": int(f.dof.sum()),
            "rates_used": int(sum(len(r) for r in z.get("rates") or [])),
        },
        extra_metrics={
            "nis_per_measurement": float(np.nansum(f.nis) / f.dof.sum()),
            "clock_drift_mps_mean": float(np.mean(m[:, 7])),
            "speed_mps_mean": float(np.mean(speed)),
        },
    )


def _rinex(rec, settings, progress):
    ep = rinex_epochs(rec, "gnss-ekf")
    if ep.ion_alpha is None:
        raise SettingsError(f"gnss-ekf: {rec.name!r}'s navigation file has no Klobuchar coefficients")
    t, sats, rhos, sigs, x = [], [], [], [], None
    for k in progress(range(len(ep.t)), total=len(ep.t), desc="gnss-ekf"):
        try:
            f = spp(
                ep.t[k],
                ep.prn,
                ep.p1[k],
                ep.eph,
                ion_alpha=ep.ion_alpha,
                ion_beta=ep.ion_beta,
                elevation_mask=np.deg2rad(settings["elevation_mask"]),
                x0=x,
            )
        except GeometryError:
            continue
        x, u = f.fix.x, f.used
        t.append(ep.t[k])
        sats.append(f.sat_xyz[u])
        rhos.append((ep.p1[k] + C_LIGHT * f.sat_clock - f.iono - f.tropo)[u])
        sigs.append(settings["sigma_scale"] * f.sigma[u])
    return np.asarray(t), {"satellites": sats, "pseudoranges": rhos, "sigmas": sigs}


def _android(rec, settings):
    s = rec["pseudoranges"]
    z = {k: [] for k in ("satellites", "pseudoranges", "sigmas")}
    doppler = settings["doppler"] and "pseudorange_rate" in s.ragged  # the 2021 derived files log none
    if doppler:
        z.update({k: [] for k in ("rate_satellites", "rate_velocities", "rates", "rate_sigmas")})
    t = []
    for i in range(len(s)):
        row = s.row(i)
        if len(row["pseudorange"]) < 4:
            continue
        t.append(s.t[i])
        z["satellites"].append(row["sat_xyz"])
        z["pseudoranges"].append(row["pseudorange"])
        z["sigmas"].append(settings["sigma_scale"] * row["sigma"])
        if doppler:
            rate = row["pseudorange_rate"] + row["sat_clock_drift"]
            ok = np.isfinite(rate) & np.all(np.isfinite(row["sat_velocity"]), axis=1)
            z["rate_satellites"].append(row["sat_xyz"][ok])
            z["rate_velocities"].append(row["sat_velocity"][ok])
            z["rates"].append(rate[ok])
            z["rate_sigmas"].append(np.full(int(ok.sum()), settings["rate_sigma"]))
    return np.asarray(t), z


PIPELINE = Pipeline(
    "gnss-ekf",
    "GNSS EKF (position, velocity, clock bias and drift) over RINEX or Android pseudoranges and Doppler",
    settings=(
        Setting("accel_psd", 1.0, "m^2/s^3", "white-acceleration spectral density per axis", POSITIVE),
        Setting("bias_psd", 100.0, "m^2/s", "clock-bias random-walk spectral density", POSITIVE),
        Setting("drift_psd", 10.0, "m^2/s^3", "clock-drift random-walk spectral density", POSITIVE),
        Setting(
            "sigma_scale",
            1.0,
            "",
            "factor on the pseudorange sigmas (RINEX: the SPP error model's; Android: the reported ones)",
            POSITIVE,
        ),
        Setting("doppler", True, "", "Android: use the pseudorange rates where logged", FLAG),
        Setting("rate_sigma", 0.5, "m/s", "Android: pseudorange-rate noise", POSITIVE),
        Setting(
            "elevation_mask",
            10.0,
            "deg",
            "RINEX: satellites lower than this are not used",
            Number(ge=0, lt=90),
        ),
    ),
    run=run,
)
