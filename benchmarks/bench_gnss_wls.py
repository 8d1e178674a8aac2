"""Weighted least squares on android2023's device_gnss.csv (weights 1 / RawPseudorangeUncertaintyMeters^2,
Sagnac-corrected): locmap's ``multilaterate_batch`` (all epochs at once, the ragged stream made dense inside
the timing) and ``multilaterate`` per epoch against gnss_lib_py's ``solve_wls``, in the same run. Each is
timed ``REPEATS`` times, interleaved, keeping the fastest; prints ms per epoch, the ratios to gnss_lib_py
(goal: at most 0.1) and the largest distance between the fixes (goal: under 1 cm).

gnss_lib_py 1.1 pins pandas 2 and xarray, so it lives in its own environment (as evidence/gnss_reference.py):
``python3 -m venv /tmp/refvenv && /tmp/refvenv/bin/pip install gnss-lib-py`` then
``PYTHONPATH=src /tmp/refvenv/bin/python benchmarks/bench_gnss_wls.py`` (uses LOCMAP_DATA or ../shared/data).
"""

from __future__ import annotations

import time

import numpy as np
from gnss_lib_py.algorithms.snapshot import solve_wls
from gnss_lib_py.parsers.google_decimeter import AndroidDerived2023

from locmap.data.loaders.android_gnss import load_android_gnss
from locmap.data.paths import data_dir
from locmap.positioning.multilateration import multilaterate
from locmap.positioning.multilateration_batch import dense, multilaterate_batch

REPEATS = 20


def theirs(ref):
    states = solve_wls(ref, weight_type="w_inv_var")
    return np.column_stack([np.asarray(states[f"{a}_rx_wls_m"], dtype=float) for a in "xyz"])


def batched(s):
    sat, rho, sig = dense(s.offsets, s.ragged["sat_xyz"], s.ragged["pseudorange"], s.ragged["sigma"])
    return multilaterate_batch(sat, rho, sig).x[:, :3]


def per_epoch(s):
    out = []
    for i in range(len(s)):
        r = s.row(i)
        out.append(multilaterate(r["sat_xyz"], r["pseudorange"], r["sigma"], earth_rotation=True).x[:3])
    return np.array(out)


def main():
    base = data_dir()
    if base is None:
        raise SystemExit("shared data not found: set LOCMAP_DATA")
    folder = base / "gnss/android2023"
    ref = AndroidDerived2023(str(folder / "google_decimeter_2023__device_gnss.csv"))
    ref["w_inv_var"] = 1.0 / ref["raw_pr_sigma_m"] ** 2
    s = load_android_gnss(folder)["pseudoranges"]
    runs = (("gnss_lib_py solve_wls", lambda: theirs(ref)), ("multilaterate_batch", lambda: batched(s)))
    runs += (("multilaterate per epoch", lambda: per_epoch(s)),)
    best, fixes = {name: np.inf for name, _ in runs}, {}
    for _ in range(REPEATS):
        for name, f in runs:
            start = time.perf_counter()
            fixes[name] = f()
            best[name] = min(best[name], time.perf_counter() - start)
    n = len(s)
    ref_name = runs[0][0]
    for name, seconds in best.items():
        d = np.linalg.norm(fixes[name] - fixes[ref_name], axis=1).max()
        print(
            f"{name:24s} {1e3 * seconds / n:8.3f} ms/epoch  ratio {seconds / best[ref_name]:.4f}  "
            f"largest distance to gnss_lib_py {d * 1e3:.3f} mm"
        )


if __name__ == "__main__":
    main()
