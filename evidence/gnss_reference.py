"""Evidence: locmap against gnss_lib_py. Broadcast satellite positions and clocks on GEONET 0759's navigation
file (every record, at toe - 1 h, toe, toe + 15 min, toe + 1 h), and weighted least squares (weights
1 / RawPseudorangeUncertaintyMeters^2) per epoch of android2023's device_gnss.csv.

gnss_lib_py 1.1 pins pandas 2 and xarray, so it lives in its own environment, not in locmap's:
``python3 -m venv /tmp/refvenv && /tmp/refvenv/bin/pip install gnss-lib-py`` then
``PYTHONPATH=src /tmp/refvenv/bin/python evidence/gnss_reference.py`` (uses LOCMAP_DATA or
../shared/data). Clocks are compared where the time lies in the ephemeris's GPS week: gnss_lib_py 1.1 does not
wrap t - toc across a week boundary (its wrap is commented out), which this file's last records cross.
"""

from __future__ import annotations

import time

import numpy as np
from gnss_lib_py.algorithms.snapshot import solve_wls
from gnss_lib_py.parsers.google_decimeter import AndroidDerived2023
from gnss_lib_py.parsers.rinex_nav import RinexNav, _estimate_sv_clock_corr
from gnss_lib_py.utils.sv_models import find_sv_states

from locmap.data.formats.rinex import read_navigation
from locmap.data.loaders.android_gnss import load_android_gnss
from locmap.data.paths import data_dir
from locmap.positioning.ephemeris import C_LIGHT, Ephemerides, satellite_clock, satellite_position
from locmap.positioning.multilateration import multilaterate


def main():
    ephemerides()
    android_wls()


def android_wls():
    folder = data_dir() / "gnss/android2023"
    ref = AndroidDerived2023(str(folder / "google_decimeter_2023__device_gnss.csv"))
    ref["w_inv_var"] = 1.0 / ref["raw_pr_sigma_m"] ** 2
    start = time.perf_counter()
    states = solve_wls(ref, weight_type="w_inv_var")
    theirs_s = time.perf_counter() - start
    theirs = np.column_stack([states[f"{a}_rx_wls_m"] for a in "xyz"])
    s = load_android_gnss(folder)["pseudoranges"]
    start = time.perf_counter()
    rows = [s.row(i) for i in range(len(s))]
    ours = [
        multilaterate(r["sat_xyz"], r["pseudorange"], r["sigma"], earth_rotation=True).x[:3] for r in rows
    ]
    ours_s = time.perf_counter() - start
    d = np.linalg.norm(np.array(ours) - theirs, axis=1)
    print(f"android2023 weighted WLS, {len(s)} epochs: max |locmap - gnss_lib_py| = {d.max() * 1e3:.3f} mm; "
          f"{ours_s / len(s) * 1e3:.2f} ms against {theirs_s / len(s) * 1e3:.2f} ms per epoch")  # fmt: skip


def ephemerides():
    path = data_dir() / "gnss/rinex/07590920.05n"
    eph = Ephemerides.from_records(read_navigation(path).records)
    ref = RinexNav(str(path))
    worst_pos, worst_clock, n = 0.0, 0.0, 0
    for j in range(len(ref)):
        one = ref.copy(cols=[j])
        week, toe, prn = float(one["gps_week"]), float(one["t_oe"]), int(one["sv_id"])
        k = np.flatnonzero((eph.prn == prn) & (np.abs(eph.t_oe - (week * 604800 + toe)) < 1e-6))
        for dt in (-3600.0, 0.0, 900.0, 3600.0):
            t = np.array([week * 604800 + toe + dt])
            states = find_sv_states(t[0] * 1000.0, one)
            want = np.array([float(states[f"{a}_sv_m"]) for a in "xyz"])
            xyz, E = satellite_position(eph, k, t)
            worst_pos = max(worst_pos, float(np.linalg.norm(xyz[0] - want)))
            n += 1
            if 0.0 <= toe + dt < 604800.0:
                clock = satellite_clock(eph, k, t, E, 1.0)[0] * C_LIGHT  # with the L1 group delay, as theirs
                theirs = float(np.ravel(_estimate_sv_clock_corr(t[0] * 1000.0, one)[0])[0])
                worst_clock = max(worst_clock, abs(clock - theirs))
    print(f"{n} satellite positions: max |locmap - gnss_lib_py| = {worst_pos * 1e3:.2f} mm")
    print(f"clocks within the week: max |locmap - gnss_lib_py| = {worst_clock:.2e} m")


if __name__ == "__main__":
    main()
