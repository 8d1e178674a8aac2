"""Particle update throughput: particle-measurement likelihood evaluations per second.

The vectorized ``locmap.localization.particle.point_log_likelihood`` (range-bearing readings, all particles
and readings at once) against a straightforward loop over particles that evaluates the same Gaussian of the
same sensor model one particle at a time, in the same run, on one core (BLAS threads pinned to 1).
``range_log_likelihood`` of range-only localization is timed as well, and the Rao-Blackwellized update
``calibrated_update`` (the marginal likelihood of a reading with the sensor calibration and correlated range
errors integrated out, and the Kalman step of every particle's calibration mean) against a loop doing the
same Kalman update one particle at a time.
Run: ``python benchmarks/bench_particles.py``.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import math  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from locmap.geometry.angles import wrap  # noqa: E402
from locmap.localization.calibration import SensorCalibration  # noqa: E402
from locmap.localization.particle import calibrated_update, point_log_likelihood  # noqa: E402
from locmap.localization.range_only import range_log_likelihood  # noqa: E402
from locmap.models.sensors import RangeBearing  # noqa: E402


def loop_log_likelihood(states, sensor, landmarks, z, R) -> np.ndarray:
    """The reference: for each particle, for each reading, the Gaussian log density of the residual."""
    Rinv = np.linalg.inv(R)
    const = -0.5 * math.log(np.linalg.det(2.0 * math.pi * R))
    out = np.empty(len(states))
    for i, x in enumerate(states):
        total = 0.0
        for lm, zj in zip(landmarks, z, strict=True):
            nu = sensor.residual(zj, sensor.h(x, lm))
            total += const - 0.5 * float(nu @ Rinv @ nu)
        out[i] = total
    return out


def loop_calibrated(states, first, cov, landmarks, z, R) -> np.ndarray:
    """The reference: per particle and reading, the 2-D Kalman update of the calibration mean and the
    Gaussian log marginal likelihood, each particle with its own covariance."""
    k = cov.shape[0]
    out = np.empty(len(states))
    for i, x in enumerate(states):
        m, c = x[first : first + k].copy(), cov.copy()
        total = 0.0
        for row, (lm, zj) in enumerate(zip(landmarks, z, strict=True)):
            d = lm - x[:2]
            r = math.hypot(d[0], d[1])
            b = float(wrap(math.atan2(d[1], d[0]) - x[2]))
            H = np.zeros((2, k))
            H[0, [0, 1, 2, 4, 5 + row]] = r, b * b * r, 1.0, 1.0, 1.0
            H[1, 3] = 1.0
            nu = zj - H @ m - np.array([0.0, b])
            nu[1] = float(wrap(nu[1]))
            S = H @ c @ H.T + R
            Sinv = np.linalg.inv(S)
            K = c @ H.T @ Sinv
            m, c = m + K @ nu, c - K @ S @ K.T
            total += -0.5 * float(nu @ Sinv @ nu) - 0.5 * math.log(np.linalg.det(2.0 * math.pi * S))
        out[i] = total
    return out


def calibrated(states, first, cov, landmarks, z, R) -> np.ndarray:
    """The vectorized Rao-Blackwellized updates of the readings in turn; the summed log likelihoods."""
    lw = np.full(len(states), -math.log(len(states)))
    ll = np.zeros(len(states))
    for row, (lm, zj) in enumerate(zip(landmarks, z, strict=True)):
        out = calibrated_update(states, first, cov, lm, row, zj, R, lw + ll)
        states, cov, ll = out.states, out.cov, ll + out.log_likelihood
    return ll


def best_time(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
    rng = np.random.default_rng(0)
    sensor = RangeBearing()
    R = np.diag([0.2, 0.03]) ** 2
    M = 4
    lm = rng.uniform(-8, 8, (M, 2))
    z = np.column_stack([rng.uniform(1, 6, M), rng.uniform(-1, 1, M)])
    small = rng.uniform([-8, -8, -np.pi], [8, 8, np.pi], (2000, 3))
    t_loop = best_time(lambda: loop_log_likelihood(small, sensor, lm, z, R), 2)
    want = loop_log_likelihood(small, sensor, lm, z, R)
    np.testing.assert_allclose(point_log_likelihood(small, sensor, lm, z, R), want, rtol=1e-9)
    loop_rate = len(small) * M / t_loop
    print(f"per-particle loop          P={len(small):>7} M={M}: {loop_rate:12.3e} evaluations/s")
    for P in (1000, 100000):
        states = rng.uniform([-8, -8, -np.pi], [8, 8, np.pi], (P, 3))
        t_vec = best_time(lambda s=states: point_log_likelihood(s, sensor, lm, z, R), 5)
        rate = P * M / t_vec
        print(
            f"vectorized range-bearing   P={P:>7} M={M}: {rate:12.3e} evaluations/s  {rate / loop_rate:6.0f}x"
        )
    states = np.column_stack([rng.uniform(-50, 50, (100000, 3)), np.ones(100000), np.zeros(100000)])
    b, r = rng.uniform(-40, 40, (M, 2)), rng.uniform(5, 50, M)
    t_ro = best_time(lambda: range_log_likelihood(states, b, r, 0.5, 0.05, 0.01), 5)
    rate = len(states) * M / t_ro
    print(f"vectorized range-only    P={len(states)} M={M}: {rate:12.3e} eval/s {rate / loop_rate:5.0f}x")
    mean0, var0 = SensorCalibration(common_std=0.1).prior(M)
    C = np.diag(var0)
    pose = rng.uniform([-8, -8, -np.pi], [8, 8, np.pi], (200, 3))
    small = np.column_stack([pose, np.ones((200, 5)), np.tile(mean0, (200, 1))])
    t_loop = best_time(lambda: loop_calibrated(small, 8, C, lm, z, R), 2)
    np.testing.assert_allclose(
        calibrated(small[:1], 8, C, lm, z, R), loop_calibrated(small[:1], 8, C, lm, z, R)
    )
    loop_rate = len(small) * M / t_loop
    print(f"per-particle Kalman loop   P={len(small):>7} M={M}: {loop_rate:12.3e} evaluations/s")
    for P in (1000, 100000):
        pose = rng.uniform([-8, -8, -np.pi], [8, 8, np.pi], (P, 3))
        states = np.column_stack([pose, np.ones((P, 5)), np.tile(mean0, (P, 1))])
        t_vec = best_time(lambda s=states: calibrated(s, 8, C, lm, z, R), 5)
        rate = P * M / t_vec
        print(
            f"Rao-Blackwellized update   P={P:>7} M={M}: {rate:12.3e} evaluations/s  {rate / loop_rate:6.0f}x"
        )


if __name__ == "__main__":
    main()
