"""Evidence: broadcast satellite positions and clocks of locmap against gnss_lib_py's, on GEONET 0759's
navigation file (every record, at toe - 1 h, toe, toe + 15 min, toe + 1 h).

gnss_lib_py 1.1 pins pandas 2 and xarray, so it lives in its own environment, not in locmap's:
``python3 -m venv /tmp/refvenv && /tmp/refvenv/bin/pip install gnss-lib-py`` then
``PYTHONPATH=src /tmp/refvenv/bin/python evidence/gnss_ephemeris_reference.py`` (uses LOCMAP_DATA or
../shared/data). Clocks are compared where the time lies in the ephemeris's GPS week: gnss_lib_py 1.1 does not
wrap t - toc across a week boundary (its wrap is commented out), which this file's last records cross.
"""

from __future__ import annotations

import numpy as np
from gnss_lib_py.parsers.rinex_nav import RinexNav, _estimate_sv_clock_corr
from gnss_lib_py.utils.sv_models import find_sv_states

from locmap.data.formats.rinex import read_navigation
from locmap.data.paths import data_dir
from locmap.positioning.ephemeris import C_LIGHT, Ephemerides, satellite_clock, satellite_position


def main():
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
