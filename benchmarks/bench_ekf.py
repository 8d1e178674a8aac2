"""EKF step time, locmap against filterpy's ExtendedKalmanFilter, measured in the same run.

One step is one predict (unicycle, noise in input space: P = F P F^T + G U G^T) and one range-bearing update
to a known landmark. Both filters use the same model functions below, so the ratio measures the filter
arithmetic and its overhead. Run: ``python benchmarks/bench_ekf.py``. Goal: ratio at most 0.5.
"""

from __future__ import annotations

import math
import time

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from locmap.estimation import ekf
from locmap.estimation.gaussian import Gaussian

DT = 0.1
LX, LY = 4.0, 3.0  # the landmark [m]
U_COV = np.diag([0.05, 0.02]) ** 2
R = np.diag([0.1, np.deg2rad(2.0)]) ** 2


def wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class Unicycle:
    """x' = x + dt [v cos th, v sin th, w] for the input u = [v, w] (m/s, rad/s)."""

    def f(self, x, u):
        v, w = float(u[0]), float(u[1])
        th = float(x[2])
        return np.array([x[0] + DT * v * math.cos(th), x[1] + DT * v * math.sin(th), wrap(th + DT * w)])

    def jacobians(self, x, u):
        v = float(u[0])
        c, s = math.cos(x[2]), math.sin(x[2])
        F = np.array([[1.0, 0.0, -DT * v * s], [0.0, 1.0, DT * v * c], [0.0, 0.0, 1.0]])
        G = np.array([[DT * c, 0.0], [DT * s, 0.0], [0.0, DT]])
        return F, G

    def normalize(self, x):
        return np.array([x[0], x[1], wrap(float(x[2]))])


class RangeBearing:
    """z = [range, bearing] of the landmark (LX, LY) seen from the pose x = [x, y, th]."""

    def h(self, x):
        dx, dy = LX - float(x[0]), LY - float(x[1])
        return np.array([math.hypot(dx, dy), wrap(math.atan2(dy, dx) - float(x[2]))])

    def jacobian(self, x):
        dx, dy = LX - float(x[0]), LY - float(x[1])
        q = dx * dx + dy * dy
        r = math.sqrt(q)
        return np.array([[-dx / r, -dy / r, 0.0], [dy / q, -dx / q, -1.0]])

    def residual(self, z, zhat):
        return np.array([z[0] - zhat[0], wrap(float(z[1] - zhat[1]))])

    def normalize(self, x):
        return np.array([x[0], x[1], wrap(float(x[2]))])


def run_locmap(steps, us, zs):
    motion, sensor = Unicycle(), RangeBearing()
    belief = Gaussian(np.array([0.0, 0.0, 0.1]), np.diag([0.01, 0.01, 0.001]))
    t0 = time.perf_counter()
    for i in range(steps):
        belief = ekf.predict(belief, motion, us[i], u_cov=U_COV)
        belief, _ = ekf.update(belief, zs[i], sensor, R)
    return time.perf_counter() - t0, belief


class UnicycleEKF(ExtendedKalmanFilter):
    """filterpy's EKF with the unicycle as its state transition (predict_x is the documented override)."""

    def predict_x(self, u=0):
        self.x = MOTION.f(self.x[:, 0], u)[:, None]


MOTION = Unicycle()


def run_filterpy(steps, us, zs):
    sensor = RangeBearing()
    f = UnicycleEKF(dim_x=3, dim_z=2)
    f.x = np.array([[0.0], [0.0], [0.1]])
    f.P = np.diag([0.01, 0.01, 0.001])
    f.R = R
    hx = lambda x: sensor.h(x[:, 0])[:, None]
    HJ = lambda x: sensor.jacobian(x[:, 0])
    res = lambda a, b: np.array([[a[0, 0] - b[0, 0]], [wrap(a[1, 0] - b[1, 0])]])
    t0 = time.perf_counter()
    for i in range(steps):
        F, G = MOTION.jacobians(f.x[:, 0], us[i])
        f.F = F
        f.Q = G @ U_COV @ G.T
        f.predict(us[i])
        f.update(zs[i][:, None], HJ, hx, residual=res)
    return time.perf_counter() - t0, f


def run_models(steps, us, zs):
    """The model calls one locmap step makes (f, F and G, h, H, residual, normalize), alone."""
    motion, sensor = Unicycle(), RangeBearing()
    x = np.array([0.0, 0.0, 0.1])
    t0 = time.perf_counter()
    for i in range(steps):
        motion.f(x, us[i])
        motion.jacobians(x, us[i])
        sensor.residual(zs[i], sensor.h(x))
        sensor.jacobian(x)
        sensor.normalize(x)
    return time.perf_counter() - t0


def main(steps: int = 5000, repeats: int = 20) -> None:
    rng = np.random.default_rng(0)
    us = np.column_stack([1.0 + 0.1 * rng.standard_normal(steps), 0.2 * rng.standard_normal(steps)])
    zs = np.column_stack([5.0 + 0.1 * rng.standard_normal(steps), 0.6 + 0.05 * rng.standard_normal(steps)])
    ours, theirs, models = [], [], []
    for _ in range(repeats):
        t, belief = run_locmap(steps, us, zs)
        ours.append(t)
        t, f = run_filterpy(steps, us, zs)
        theirs.append(t)
        models.append(run_models(steps, us, zs))
    agree = np.max(np.abs(belief.mean - f.x[:, 0]))
    t_ours, t_theirs, t_models = min(ours) / steps, min(theirs) / steps, min(models) / steps
    print(f"EKF predict+update (3-state unicycle, range-bearing), best of {repeats} x {steps} steps")
    print(f"  locmap   {t_ours * 1e6:8.2f} us/step")
    print(f"  filterpy {t_theirs * 1e6:8.2f} us/step")
    print(f"  of which the model calls both filters make: {t_models * 1e6:.2f} us/step")
    own, ref = t_ours - t_models, t_theirs - t_models
    print(
        f"  filter arithmetic alone (step minus model calls): locmap {own * 1e6:.2f}, "
        f"filterpy {ref * 1e6:.2f} us/step, ratio {own / ref:.3f}"
    )
    print(
        f"  ratio locmap/filterpy = {t_ours / t_theirs:.3f}  (goal <= 0.5); final means differ by {agree:.1e}"
    )


if __name__ == "__main__":
    main()
