"""The gnss-ins filter's speed on the planetary rover's run 3 (369 s, IMU at 200 Hz, receiver at 1 Hz,
non-holonomic updates at 10 Hz), against filterpy's KalmanFilter doing the covariance arithmetic alone in the
same run.

Timed: ``gnss-ins``'s whole ``run`` with its defaults (calibration, the two lever-arm runs, the filter; the
recording loaded before), as the runner's ``realtime_factor`` times it, in CPU time and wall time, best of
three. The reference does, for the same 15 states, what any Python EKF must at least do here: one predict
per covariance sub-step (P = F P F^T + Q, 20 Hz) and the same number of GNSS (3-row) and constraint (1-row)
updates, with no mechanization at all. Printed: real-time factors and the ratio of the two times.
Run: ``python benchmarks/bench_ins.py`` (LOCMAP_DATA or ../shared/data). Goal: real time x 300 or more.
"""

from __future__ import annotations

import time

import numpy as np
from filterpy.kalman import KalmanFilter

from locmap.data.datasets import load_recording
from locmap.pipelines.registry import get


def timed(fn):
    c, w = time.process_time(), time.perf_counter()
    out = fn()
    return out, time.process_time() - c, time.perf_counter() - w


def reference(n_predict: int, n_gnss: int, n_nhc: int) -> None:
    kf = KalmanFilter(dim_x=15, dim_z=3)
    rng = np.random.default_rng(0)
    kf.F = np.eye(15) + 0.05 * np.diag(np.ones(12), 3)
    kf.Q = 1e-6 * np.eye(15)
    H3, H1 = np.zeros((3, 15)), np.zeros((1, 15))
    H3[:, :3], H1[0, 4] = np.eye(3), 1.0
    every_gnss, every_nhc = n_predict // max(n_gnss, 1), n_predict // max(n_nhc, 1)
    for k in range(n_predict):
        kf.predict()
        if k % every_gnss == 0:
            kf.update(rng.normal(size=3), R=0.0625 * np.eye(3), H=H3)
        if k % every_nhc == 0:
            kf.update(np.zeros(1), R=np.array([[0.01]]), H=H1)


def main():
    rec = load_recording("planetary3")
    p = get("gnss-ins")
    settings = p.resolve({})
    p.run(rec, settings, None, lambda it, **k: it)  # compiles (or loads the cache) outside the timing
    best = None
    for _ in range(3):
        result, cpu, wall = timed(lambda: p.run(rec, settings, None, lambda it, **k: it))
        best = (cpu, wall) if best is None or cpu < best[0] else best
    span = float(result.t[-1] - result.t[0])
    c = result.counters
    n_predict = len(result.t)
    _, rcpu, rwall = timed(lambda: reference(n_predict, c["gnss_fixes_used"], c["nhc_updates"]))
    print(
        f"gnss-ins on planetary3 ({span:.0f} s, {c['imu_samples']} IMU samples, {n_predict} covariance "
        f"epochs, {c['gnss_fixes_used']} fixes, {c['nhc_updates']} constraint updates):\n"
        f"  CPU {best[0]:.3f} s -> x{span / best[0]:.0f} real time; "
        f"wall {best[1]:.3f} s -> x{span / best[1]:.0f}\n"
        f"filterpy KalmanFilter, the covariance arithmetic of the main run alone: CPU {rcpu:.3f} s "
        f"(x{span / rcpu:.0f}), wall {rwall:.3f} s\n"
        f"ratio gnss-ins (whole run, calibration included) / reference: {best[0] / rcpu:.2f} (CPU)"
    )


if __name__ == "__main__":
    main()
