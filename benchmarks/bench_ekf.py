"""EKF step time, locmap against filterpy's ExtendedKalmanFilter, measured in the same run.

One step is one predict (unicycle, noise in input space: P = F P F^T + G U G^T) and one range-bearing update
to a known landmark. The model arithmetic is written once, on floats (``_unicycle``, ``_range_bearing``, ...);
each filter gets it through adapters in its own array shapes (1-D for locmap, columns for filterpy), so both
pay the same for the model, and both do the same model work: locmap's update wraps the corrected heading
by the model's ``normalize``, so filterpy's loop wraps its corrected heading with the same adapter (without
it the two give different means whenever an update carries the heading across +-pi). filterpy takes its
process noise in state space, so its loop forms G U G^T itself (as a user of filterpy must). The runs are
interleaved, many short repeats, best of each, so a busy machine slows both alike. Printed: the whole-step
ratio, and the ratio of the filter arithmetic alone (each step minus its own model calls, timed
separately), for locmap twice: with the model's value and Jacobians as separate calls (as filterpy's API
takes them) and with models that offer both in one call (``f_and_jacobians``, ``h_and_jacobian``), which
locmap's EKF prefers; the arithmetic inside is the same function. Run: ``python benchmarks/bench_ekf.py``.
Goal: ratio at most 0.5.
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
X0, P0 = (0.0, 0.0, 0.1), np.diag([0.01, 0.01, 0.001])


def wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _unicycle(x, y, th, v, w):
    """x' = x + dt [v cos th, v sin th, w] for the input [v, w] (m/s, rad/s), and its Jacobians F, G."""
    c, s = math.cos(th), math.sin(th)
    new = (x + DT * v * c, y + DT * v * s, wrap(th + DT * w))
    F = ((1.0, 0.0, -DT * v * s), (0.0, 1.0, DT * v * c), (0.0, 0.0, 1.0))
    G = ((DT * c, 0.0), (DT * s, 0.0), (0.0, DT))
    return new, F, G


def _range_bearing(x, y, th):
    """z = [range, bearing] of the landmark (LX, LY) from the pose [x, y, th], and its Jacobian H."""
    dx, dy = LX - x, LY - y
    q = dx * dx + dy * dy
    r = math.sqrt(q)
    return (r, wrap(math.atan2(dy, dx) - th)), ((-dx / r, -dy / r, 0.0), (dy / q, -dx / q, -1.0))


class Unicycle:
    """locmap's adapter: 1-D states and inputs."""

    def f(self, x, u):
        x0, x1, th = x.tolist()
        return np.array(_unicycle(x0, x1, th, *u.tolist())[0])

    def jacobians(self, x, u):
        x0, x1, th = x.tolist()
        _, F, G = _unicycle(x0, x1, th, *u.tolist())
        return np.array(F), np.array(G)


class FusedUnicycle(Unicycle):
    """The same adapter, also offering the value and the Jacobians from one evaluation."""

    def f_and_jacobians(self, x, u):
        x0, x1, th = x.tolist()
        new, F, G = _unicycle(x0, x1, th, *u.tolist())
        return np.array(new), np.array(F), np.array(G)


class RangeBearing:
    """locmap's adapter: 1-D states and measurements; the state's heading is wrapped after an update."""

    def h(self, x):
        return np.array(_range_bearing(*x.tolist())[0])

    def jacobian(self, x):
        return np.array(_range_bearing(*x.tolist())[1])

    def residual(self, z, zhat):
        (z0, z1), (h0, h1) = z.tolist(), zhat.tolist()
        return np.array((z0 - h0, wrap(z1 - h1)))

    def normalize(self, x):
        x0, x1, th = x.tolist()
        return np.array((x0, x1, wrap(th)))


class FusedRangeBearing(RangeBearing):
    """The same adapter, also offering the prediction and its Jacobian from one evaluation."""

    def h_and_jacobian(self, x):
        zhat, H = _range_bearing(*x.tolist())
        return np.array(zhat), np.array(H)


def _column(x):
    return [v for (v,) in x.tolist()]


class UnicycleEKF(ExtendedKalmanFilter):
    """filterpy's EKF with the unicycle as its state transition (predict_x is the documented override)."""

    def predict_x(self, u=0):
        x0, x1, th = _column(self.x)
        new = _unicycle(x0, x1, th, *u.tolist())[0]
        self.x = np.array(new).reshape(3, 1)


def _fp_jacobians(x, u):
    x0, x1, th = _column(x)
    _, F, G = _unicycle(x0, x1, th, *u.tolist())
    return np.array(F), np.array(G)


def _fp_h(x):
    return np.array(_range_bearing(*_column(x))[0]).reshape(2, 1)


def _fp_jacobian(x):
    return np.array(_range_bearing(*_column(x))[1])


def _fp_residual(z, zhat):
    (z0, z1), (h0, h1) = _column(z), _column(zhat)
    return np.array((z0 - h0, wrap(z1 - h1))).reshape(2, 1)


def _fp_normalize(x):
    x0, x1, th = _column(x)
    return np.array((x0, x1, wrap(th))).reshape(3, 1)


def run_locmap(us, zs, fused=False):
    motion, sensor = (FusedUnicycle(), FusedRangeBearing()) if fused else (Unicycle(), RangeBearing())
    belief = Gaussian(np.array(X0), P0)
    t0 = time.perf_counter()
    for u, z in zip(us, zs, strict=True):
        belief = ekf.predict(belief, motion, u, u_cov=U_COV)
        belief, _ = ekf.update(belief, z, sensor, R)
    return time.perf_counter() - t0, belief.mean


def run_fused(us, zs):
    return run_locmap(us, zs, fused=True)


def run_filterpy(us, zs):
    f = UnicycleEKF(dim_x=3, dim_z=2)
    f.x, f.P, f.R = np.array(X0).reshape(3, 1), P0.copy(), R
    zcols = zs.reshape(len(zs), 2, 1)
    t0 = time.perf_counter()
    for u, z in zip(us, zcols, strict=True):
        F, G = _fp_jacobians(f.x, u)
        f.F = F
        f.Q = G.dot(U_COV).dot(G.T)
        f.predict(u)
        f.update(z, _fp_jacobian, _fp_h, residual=_fp_residual)
        f.x = _fp_normalize(f.x)
    return time.perf_counter() - t0, f.x[:, 0]


def models_locmap(us, zs):
    """The model calls one locmap step makes (f, F and G, h, residual, H, normalize), alone."""
    motion, sensor = Unicycle(), RangeBearing()
    x = np.array(X0)
    t0 = time.perf_counter()
    for u, z in zip(us, zs, strict=True):
        motion.f(x, u)
        motion.jacobians(x, u)
        sensor.residual(z, sensor.h(x))
        sensor.jacobian(x)
        sensor.normalize(x)
    return time.perf_counter() - t0


def models_fused(us, zs):
    """The model calls one locmap step makes with fused models (f with F and G, h with H, residual,
    normalize), alone."""
    motion, sensor = FusedUnicycle(), FusedRangeBearing()
    x = np.array(X0)
    t0 = time.perf_counter()
    for u, z in zip(us, zs, strict=True):
        motion.f_and_jacobians(x, u)
        zhat, _ = sensor.h_and_jacobian(x)
        sensor.residual(z, zhat)
        sensor.normalize(x)
    return time.perf_counter() - t0


def models_filterpy(us, zs):
    """The model calls one filterpy step makes (F and G, f, H, h, residual, the heading wrap), alone."""
    f = UnicycleEKF(dim_x=3, dim_z=2)
    x = np.array(X0).reshape(3, 1)
    f.x = x
    zcols = zs.reshape(len(zs), 2, 1)
    t0 = time.perf_counter()
    for u, z in zip(us, zcols, strict=True):
        _fp_jacobians(x, u)
        f.predict_x(u)
        f.x = x
        _fp_jacobian(x)
        _fp_residual(z, _fp_h(x))
        _fp_normalize(x)
    return time.perf_counter() - t0


def main(steps: int = 100, repeats: int = 600) -> None:
    rng = np.random.default_rng(0)
    us = np.column_stack([1.0 + 0.1 * rng.standard_normal(steps), 0.2 * rng.standard_normal(steps)])
    zs = np.column_stack([5.0 + 0.1 * rng.standard_normal(steps), 0.6 + 0.05 * rng.standard_normal(steps)])
    runs = {"locmap": run_locmap, "locmap fused": run_fused, "filterpy": run_filterpy}
    models = {"locmap": models_locmap, "locmap fused": models_fused, "filterpy": models_filterpy}
    best = {name: [math.inf, math.inf] for name in runs}  # (step, model calls) [s per step]
    means = {}
    for _ in range(repeats):
        for name, run in runs.items():
            t, means[name] = run(us, zs)
            best[name][0] = min(best[name][0], t / steps)
            best[name][1] = min(best[name][1], models[name](us, zs) / steps)
    agree = max(np.max(np.abs(means[name] - means["filterpy"])) for name in runs)
    step = {k: v[0] * 1e6 for k, v in best.items()}
    alone = {k: (v[0] - v[1]) * 1e6 for k, v in best.items()}
    print(f"EKF predict+update (3-state unicycle, range-bearing), best of {repeats} x {steps} steps")
    for name in runs:
        print(f"  {name:<13} {step[name]:7.2f} us/step, of which model calls {step[name] - alone[name]:.2f}")
    for name in ("locmap", "locmap fused"):
        print(
            f"  {name}/filterpy: step {step[name] / step['filterpy']:.3f}, filter arithmetic alone "
            f"{alone[name] / alone['filterpy']:.3f}"
        )
    print(
        f"  ratio (fused models, locmap's preferred call) = {step['locmap fused'] / step['filterpy']:.3f}"
        f"  (goal <= 0.5); final means differ by {agree:.1e}"
    )


if __name__ == "__main__":
    main()
