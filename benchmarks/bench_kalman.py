"""KF predict + update per step: locmap's KalmanFilter against filterpy's KalmanFilter, in the same run.

A 4-state constant-velocity model with 2-D position measurements. Both filters run the same measurement
sequence; the loops are interleaved and each timed ``REPEATS`` times, keeping the fastest: short runs, many
times, so that background load on a shared machine rarely touches the best of either. Prints the time per
step of each and the ratio locmap / filterpy (goal: at most 0.5).

    python benchmarks/bench_kalman.py [steps]
"""

from __future__ import annotations

import sys
import time

import numpy as np
from filterpy.kalman import KalmanFilter as FilterpyKF

from locmap import Gaussian
from locmap.estimation.kalman import KalmanFilter
from locmap.estimation.linear_gaussian import constant_velocity, simulate

REPEATS = 40


def run_locmap(model, prior, zs):
    kf = KalmanFilter.from_model(model, prior)
    start = time.perf_counter()
    for z in zs:
        kf.predict()
        kf.update(z)
    return time.perf_counter() - start, kf.mean


def run_filterpy(model, prior, zs):
    kf = FilterpyKF(dim_x=4, dim_z=2)
    kf.F, kf.H, kf.Q, kf.R = model.F, model.H, model.Q, model.R
    kf.x = prior.mean.reshape(-1, 1).copy()
    kf.P = prior.cov.copy()
    start = time.perf_counter()
    for z in zs:
        kf.predict()
        kf.update(z)
    return time.perf_counter() - start, kf.x.ravel()


def main(steps: int = 2000) -> None:
    model = constant_velocity(dim=2, dt=0.1, q=1.0, r=0.5)
    prior = Gaussian(np.zeros(4), np.diag([10.0, 10.0, 1.0, 1.0]))
    _, zs = simulate(model, prior, steps, np.random.default_rng(0))
    zs = list(zs)  # both loops iterate over the same (2,) arrays
    best = {"locmap": np.inf, "filterpy": np.inf}
    for _ in range(REPEATS):
        t_ours, x_ours = run_locmap(model, prior, zs)
        t_ref, x_ref = run_filterpy(model, prior, zs)
        best["locmap"] = min(best["locmap"], t_ours)
        best["filterpy"] = min(best["filterpy"], t_ref)
    if not np.allclose(x_ours, x_ref, rtol=1e-9, atol=1e-9):
        raise SystemExit(f"the filters disagree: {x_ours} vs {x_ref}")
    per_step = {name: t / steps * 1e6 for name, t in best.items()}
    print(f"KF predict+update, 4-state CV model, 2-D position, {steps} steps, best of {REPEATS}")
    print(f"  locmap KalmanFilter   {per_step['locmap']:8.2f} us/step")
    print(f"  filterpy KalmanFilter {per_step['filterpy']:8.2f} us/step")
    print(f"  ratio locmap/filterpy {per_step['locmap'] / per_step['filterpy']:8.3f}  (goal <= 0.5)")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 2000)
