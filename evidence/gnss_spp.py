"""Evidence for single-point positioning from RINEX: GEONET 0759, the full hour (120 epochs at 30 s).

Errors are ENU about the header's APPROX POSITION XYZ (the station's coordinate; antenna offsets 0), RMSE over
every epoch, for the default (Klobuchar, Saastamoinen, 10 deg mask, elevation weights), with each model
taken away, and on C1 carrier-smoothed with L1 (Hatch filter) over windows of 5, 10 and 20 epochs.
Run: python evidence/gnss_spp.py  (uses LOCMAP_DATA or ../shared/data; a few seconds)
"""

from __future__ import annotations

import time

import numpy as np

from locmap.data.formats.rinex import read_navigation, read_observations
from locmap.data.paths import data_dir
from locmap.geometry.wgs84 import ecef_to_enu, ecef_to_geodetic
from locmap.positioning.ephemeris import C_LIGHT, F_L1, Ephemerides
from locmap.positioning.hatch import hatch_smooth
from locmap.positioning.spp import spp

VARIANTS = (
    ("default: Klobuchar, Saastamoinen, elevation weights", {}),
    ("equal weights", {"weighting": "equal"}),
    ("L1/L2 ionosphere-free (C1, P2)", {"ionosphere": "iono-free"}),
    ("no ionosphere model", {"ionosphere": "none"}),
    ("no troposphere model", {"troposphere_model": False}),
    ("neither atmosphere model", {"ionosphere": "none", "troposphere_model": False}),
    ("Hatch-smoothed C1, window 5 epochs (150 s)", {"hatch": 5}),
    ("Hatch-smoothed C1, window 10 epochs (300 s)", {"hatch": 10}),
    ("Hatch-smoothed C1, window 20 epochs (600 s)", {"hatch": 20}),
)


def main():
    base = data_dir()
    if base is None:
        raise SystemExit("shared data not found: set LOCMAP_DATA")
    t0 = time.perf_counter()
    obs = read_observations(base / "gnss/rinex/07590920.05o")
    nav = read_navigation(base / "gnss/rinex/07590920.05n")
    print(f"read observations and navigation in {time.perf_counter() - t0:.3f} s: {len(obs.t)} epochs, "
          f"{len(obs.satellites)} satellites, {len(nav.records['prn'])} ephemerides")  # fmt: skip
    eph = Ephemerides.from_records(nav.records)
    lat, lon, h = ecef_to_geodetic(obs.approx_xyz)
    print(
        f"{'variant':55s} "
        + " ".join(f"{c:>6s}" for c in ("east", "north", "up", "horiz", "vert", "3-D"))
        + "  ms/epoch"
    )
    for label, options in VARIANTS:
        err, x, sats = [], None, []
        start = time.perf_counter()
        options = dict(options)
        code = obs.obs["C1"]
        if "hatch" in options:
            slip = (obs.lli["L1"] & 1) > 0
            code, _ = hatch_smooth(
                code, obs.obs["L1"], C_LIGHT / F_L1, window=options.pop("hatch"), slip=slip
            )
        for k, t in enumerate(obs.t):
            f = spp(t, obs.prn(), code[k], eph, p2=obs.obs["P2"][k], ion_alpha=nav.ion_alpha,
                    ion_beta=nav.ion_beta, x0=x, **options)  # fmt: skip
            x = f.fix.x
            err.append(ecef_to_enu(x[:3], lat, lon, h))
            sats.append(f.used.sum())
        ms = 1e3 * (time.perf_counter() - start) / len(obs.t)
        e = np.array(err)
        rms = np.sqrt(np.mean(e**2, axis=0))
        hor, ver = np.hypot(rms[0], rms[1]), rms[2]
        numbers = " ".join(f"{v:6.3f}" for v in (*rms, hor, ver, np.hypot(hor, ver)))
        print(
            f"{label:55s} {numbers}  {ms:.2f}   (mean up {e[:, 2].mean():+.2f} m, {np.mean(sats):.1f} sats)"
        )


if __name__ == "__main__":
    main()
