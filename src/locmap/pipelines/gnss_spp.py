"""Pipeline ``gnss-spp``: GPS single-point positioning per epoch from RINEX code pseudoranges.

Each epoch of a RINEX recording (``locmap.data.loaders.rinex``) is solved alone by
``locmap.positioning.spp.spp``: satellites and clocks from the broadcast ephemerides, Klobuchar ionosphere
(or the L1/L2 ionosphere-free combination), Saastamoinen troposphere, an elevation mask, elevation-dependent
weights (RTKLIB's error model) and optionally RAIM fault detection and exclusion; the previous epoch's fix
starts the next. Without RAIM or the iono-free combination all epochs are solved at once by
``locmap.positioning.spp_batch`` (the same model; fixes within 2 mm of ``spp``'s on 0759, 14 times faster).
With ``hatch_window`` > 1 the L1 code is first carrier-smoothed
(``locmap.positioning.hatch``; restarts at loss-of-lock flags, gaps and jumps). The estimate is a
``position3`` Result in ENU about the station (the truth's origin), scored by the runner; the receiver clock
bias [m] goes to states.npz. Files: ``estimate.csv`` (t, ECEF, geodetic) and ``epochs.csv`` (clock bias,
DOPs, satellites used and excluded per epoch).
"""

from __future__ import annotations

import numpy as np

from ..data.recording import Recording
from ..errors import GeometryError, SettingsError
from ..positioning.dop import dop
from ..positioning.ephemeris import C_LIGHT, F_L1
from ..positioning.hatch import hatch_smooth
from ..positioning.spp import IONOSPHERE, WEIGHTING, spp
from ..positioning.spp_batch import BATCH_OPTIONS, spp_batch
from .base import Pipeline, Result, Setting, States
from .gnss_common import csv_bytes, enu_result, rinex_epochs
from .kinds import FLAG, POSITIVE, Choice, Integer, Number

EPOCHS_HEADER = "t,clock_bias_m,gdop,pdop,hdop,vdop,tdop,satellites,excluded"


def run(rec: Recording, settings: dict, rng: np.random.Generator, progress) -> Result:
    ep = rinex_epochs(rec, "gnss-spp")
    code = _smoothed(ep, settings["hatch_window"])
    iono = settings["ionosphere"]
    if iono == "iono-free" and ep.p2 is None:
        raise SettingsError(f"gnss-spp: ionosphere=iono-free needs L2 code, which {rec.name!r} lacks")
    if iono == "klobuchar" and ep.ion_alpha is None:
        raise SettingsError(f"gnss-spp: {rec.name!r}'s navigation file has no Klobuchar coefficients")
    options = dict(
        p2=ep.p2 if iono == "iono-free" or settings["raim"] else None,
        ion_alpha=ep.ion_alpha,
        ion_beta=ep.ion_beta,
        ionosphere=iono,
        troposphere_model=settings["troposphere"],
        elevation_mask=np.deg2rad(settings["elevation_mask"]),
        weighting=settings["weighting"],
        sigma=settings["sigma"],
        sigma_scale=settings["sigma_scale"],
        raim=settings["raim"],
        p_fa=settings["p_fa"],
    )
    if not settings["raim"] and iono != "iono-free":
        return _result(rec, ep, *_batched(ep, code, options))
    t, xs, covs, rows, x = [], [], [], [], None
    for k in progress(range(len(ep.t)), total=len(ep.t), desc="gnss-spp"):
        kw = dict(options, p2=None if options["p2"] is None else options["p2"][k])
        try:
            f = spp(ep.t[k], ep.prn, code[k], ep.eph, x0=x, **kw)
        except GeometryError:
            continue
        x = f.fix.x
        d = f.dop
        t.append(ep.t[k])
        xs.append(x)
        covs.append(f.fix.cov)
        rows.append((x[3], d.gdop, d.pdop, d.hdop, d.vdop, d.tdop, f.used.sum(), f.excluded.sum()))
    return _result(rec, ep, t, xs, covs, rows)


def _batched(ep, code, options):
    """The epochs of L1 ``code`` solved at once by ``spp_batch`` (same model; no RAIM or iono-free there)."""
    f = spp_batch(
        ep.t,
        ep.prn,
        code,
        ep.eph,
        **{k: options[k] for k in BATCH_OPTIONS},
    )
    t, xs, covs, rows = [], [], [], []
    for k in np.flatnonzero(np.all(np.isfinite(f.x), axis=1)):
        d = dop(f.sat_xyz[k][f.used[k]], f.x[k, :3])
        t.append(ep.t[k])
        xs.append(f.x[k])
        covs.append(f.cov[k] * options["sigma_scale"] ** 2)
        rows.append((f.x[k, 3], d.gdop, d.pdop, d.hdop, d.vdop, d.tdop, f.used[k].sum(), 0))
    return t, xs, covs, rows


def _result(rec, ep, t, xs, covs, rows) -> Result:
    if not xs:
        raise SettingsError(f"gnss-spp: recording {rec.name!r}: no epoch could be solved")
    t, x, P = np.asarray(t), np.asarray(xs), np.asarray(covs)
    failed = len(ep.t) - len(t)
    epochs = np.column_stack([t, np.asarray(rows, dtype=float)])
    return enu_result(
        rec,
        t,
        x[:, :3],
        P[:, :3, :3],
        States(t, x[:, 3:4], ("clock_bias",), ("m",)),
        files={"epochs.csv": csv_bytes(EPOCHS_HEADER, epochs)},
        counters={
            "epochs": len(ep.t),
            "epochs_solved": len(t),
            "epochs_failed": failed,
            "pseudoranges_used": int(epochs[:, 7].sum()),
            "satellites_excluded": int(epochs[:, 8].sum()),
        },
        extra_metrics={
            "codes": [c for c in ep.codes if c is not None],
            "clock_bias_m_mean": float(np.mean(x[:, 3])),
            "hdop_mean": float(np.mean(epochs[:, 4])),
            "pdop_mean": float(np.mean(epochs[:, 3])),
            "satellites_mean": float(np.mean(epochs[:, 7])),
        },
    )


def _smoothed(ep, window: int) -> np.ndarray:
    """The L1 code, carrier-smoothed over ``window`` epochs where the file has L1 phase and window > 1."""
    if window <= 1:
        return ep.p1
    if ep.phase is None:
        raise SettingsError("gnss-spp: hatch_window > 1 needs L1 carrier phase, which the file lacks")
    smooth, _ = hatch_smooth(ep.p1, ep.phase, C_LIGHT / F_L1, window=window, slip=ep.slip)
    return smooth


PIPELINE = Pipeline(
    "gnss-spp",
    "GPS single-point positioning per epoch from RINEX: broadcast orbits, atmosphere models, RAIM, Hatch",
    settings=(
        Setting(
            "ionosphere",
            "klobuchar",
            "",
            "klobuchar (the navigation header's model), iono-free (L1/L2 code combination) or none",
            Choice(*IONOSPHERE),
        ),
        Setting("troposphere", True, "", "Saastamoinen zenith delay with a mapping function", FLAG),
        Setting(
            "elevation_mask", 10.0, "deg", "satellites lower than this are not used", Number(ge=0, lt=90)
        ),
        Setting(
            "weighting",
            "elevation",
            "",
            "elevation: RTKLIB's error model (code, orbit, atmosphere residuals); equal: sigma for all",
            Choice(*WEIGHTING),
        ),
        Setting("sigma", 0.3, "m", "code noise at the zenith (a = b of the error model)", POSITIVE),
        Setting(
            "sigma_scale",
            1.0,
            "",
            "factor on the error model's sigmas (weights unchanged; RAIM's test takes the sigmas as right)",
            POSITIVE,
        ),
        Setting("raim", False, "", "chi-square fault detection and exclusion of one satellite", FLAG),
        Setting("p_fa", 1e-3, "", "RAIM's false-alarm probability per test", Number(gt=0, lt=1)),
        Setting(
            "hatch_window",
            1,
            "epochs",
            "carrier-smooth the L1 code over this many epochs (1: no smoothing)",
            Integer(ge=1),
        ),
    ),
    run=run,
)
