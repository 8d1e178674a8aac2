"""EKF-SLAM per-update cost against the number of landmarks M (state size n = 3 + 2M), with the fitted
exponent of time ~ M^p, and its ratio to the dense textbook update (full H, Joseph form, O(n^3)) in the same
run.

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_ekf_slam.py   (one thread: steadier timings)
"""

from __future__ import annotations

import time

import numpy as np

from locmap.estimation.ekf import FunctionModel, update
from locmap.estimation.gaussian import Gaussian
from locmap.models.sensors import RangeBearing
from locmap.slam.ekf_slam import EkfSlam

SENSOR = RangeBearing()
R = np.diag([0.1**2, 0.02**2])
SIZES = (25, 50, 100, 200, 250, 300, 400, 500)


def build(m: int, rng) -> EkfSlam:
    slam = EkfSlam([0.0, 0.0, 0.0], np.diag([0.01, 0.01, 0.001]), SENSOR, R, capacity=m)
    for _ in range(m):
        slam.add_landmark([rng.uniform(2.0, 20.0), rng.uniform(-3.0, 3.0)])
    return slam


def time_sparse(slam: EkfSlam, repeats: int) -> float:
    z = SENSOR.h(slam.pose, slam.landmarks[slam.size // 2])
    best = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(repeats):
            slam.update(slam.size // 2, z)
        best = min(best, (time.perf_counter() - t0) / repeats)
    return best


def time_dense(slam: EkfSlam, repeats: int) -> float:
    j = 3 + 2 * (slam.size // 2)

    def h(x):
        return SENSOR.h(x[:3], x[j : j + 2])

    def H(x):
        Hx, Hl = SENSOR.jacobians(x[:3], x[j : j + 2])
        out = np.zeros((2, len(x)))
        out[:, :3], out[:, j : j + 2] = Hx, Hl
        return out

    model = FunctionModel(h=h, H=H, residual=SENSOR.residual)
    belief = slam.belief()
    z = h(belief.mean)
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(repeats):
            update(Gaussian._trusted(belief.mean, belief.cov), z, model, R)
        best = min(best, (time.perf_counter() - t0) / repeats)
    return best


def main() -> None:
    rng = np.random.default_rng(0)
    rows = []
    print(f"{'M':>5} {'n':>5} {'sparse [ms]':>12} {'dense [ms]':>11} {'dense/sparse':>13}")
    for m in SIZES:
        slam = build(m, rng)
        sparse = time_sparse(slam, max(3, 4000 // m))
        dense = time_dense(slam, max(1, 400 // m))
        rows.append((m, sparse, dense))
        print(f"{m:>5} {slam.n:>5} {1e3 * sparse:>12.3f} {1e3 * dense:>11.3f} {dense / sparse:>13.1f}")
    big = [r for r in rows if r[0] >= 200]  # below, the fixed per-call cost dominates
    logm = np.log([r[0] for r in big])
    p_sparse = np.polyfit(logm, np.log([r[1] for r in big]), 1)[0]
    p_dense = np.polyfit(logm, np.log([r[2] for r in big]), 1)[0]
    fixed = rows[0][1]  # the per-call cost at the smallest map: Python and the sensor model
    p_net = np.polyfit(logm, np.log([r[1] - fixed for r in big]), 1)[0]
    print(f"fitted exponent (M >= 200): EKF-SLAM update {p_sparse:.2f}, dense reference {p_dense:.2f}")
    print(f"EKF-SLAM exponent of time minus the M = {rows[0][0]} per-call cost: {p_net:.2f}")
    print(f"ratio dense / EKF-SLAM at M = {rows[-1][0]}: {rows[-1][2] / rows[-1][1]:.1f}")


if __name__ == "__main__":
    main()
