"""UMBmark (Borenstein and Feng): the bidirectional square-path test of a differential drive's systematic
errors.

The robot drives a square of side L [m] by its own odometry, clockwise and counter-clockwise, starting at the
origin facing +x, and stops where its odometry says it started. The return error eps = (x_true - x_odo,
y_true - y_odo) of each run is measured externally. Two systematic errors dominate: unequal wheel diameters
E_d = D_R / D_L bend every straight leg by beta (type B), and a wrong wheelbase E_b = b_actual / b makes every
90 degree turn short or long by alpha (type A). With the centres of gravity (x_cw, y_cw) and (x_ccw, y_ccw)
of the return errors of each direction, in this frame:

    alpha = (x_cw + x_ccw) / (-4 L),  beta = (x_cw - x_ccw) / (-4 L)   [rad]
    R = (L / 2) / sin(beta / 2),  E_d = (R + b / 2) / (R - b / 2),  E_b = (pi / 2) / (pi / 2 - alpha)

(Borenstein and Feng's formulas, in radians; b is the nominal wheelbase). They are first order in the
errors (a few percent off at beta ~ 0.02 rad); ``calibrate`` iterates test and correction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..models.drives import DifferentialDrive

__all__ = ["SquareRun", "UMBmark", "calibrate", "estimate", "square_run"]


@dataclass(frozen=True)
class SquareRun:
    """One square run: the true and the odometry's poses ``(K, 3)`` and the return error eps (2,) [m]."""

    direction: str
    true_path: np.ndarray
    odometry_path: np.ndarray

    @property
    def return_error(self) -> np.ndarray:
        """eps = true final position - odometry final position [m]."""
        return self.true_path[-1, :2] - self.odometry_path[-1, :2]


@dataclass(frozen=True)
class UMBmark:
    """Centres of gravity (2,) [m] of the return errors per direction, alpha, beta [rad], E_d, E_b."""

    cg_cw: np.ndarray
    cg_ccw: np.ndarray
    alpha: float
    beta: float
    E_d: float
    E_b: float

    @property
    def max_return_error(self) -> float:
        """Borenstein's measure of odometric accuracy: max(|cg_cw|, |cg_ccw|) [m]."""
        return float(max(np.hypot(*self.cg_cw), np.hypot(*self.cg_ccw)))


def square_run(
    actual: DifferentialDrive,
    believed: DifferentialDrive,
    side: float,
    direction: str,
    rng: np.random.Generator | None = None,
    k: float = 0.0,
    bump_rate: float = 0.0,
    bump_std: float = 0.0,
    step: float = 0.05,
) -> SquareRun:
    """Drive a square of ``side`` [m] by the ``believed`` drive's odometry; the robot moves by ``actual``.

    Each step the robot turns its wheels by ``believed.inverse`` of the planned body step (legs in steps of
    ``step`` [m], turns on the spot in 5 degree steps); the encoders report those travels and the odometry
    integrates them with ``believed``, so it traces the planned square exactly. The true pose follows
    ``actual.f`` of the travels plus non-systematic errors: slip of variance ``k`` [m^2/m] per metre per
    wheel and, with probability ``bump_rate`` per metre of travel, a bump adding N(0, ``bump_std``^2) [m] to
    one wheel (both need ``rng``).
    """
    if direction not in ("cw", "ccw"):
        raise InputError(f"direction must be 'cw' or 'ccw', got {direction!r}")
    if not side > 0 or not step > 0:
        raise InputError(f"side and step must be positive, got {side!r} and {step!r}")
    if (k > 0 or bump_rate > 0) and rng is None:
        raise InputError("slip and bumps need a numpy.random.Generator rng")
    turn = np.pi / 2 if direction == "ccw" else -np.pi / 2
    n_leg, n_turn = max(1, round(side / step)), 18
    leg = np.tile([side / n_leg, 0.0], (n_leg, 1))
    rot = np.tile([0.0, turn / n_turn], (n_turn, 1))
    body = np.concatenate([np.concatenate([leg, rot]) for _ in range(4)])
    wheels = believed.inverse(body)
    moved = wheels.copy()
    if k > 0:
        moved += rng.standard_normal(wheels.shape) * np.sqrt(k * np.abs(wheels))
    if bump_rate > 0:
        hit = rng.random(wheels.shape) < bump_rate * np.abs(wheels)
        moved += hit * rng.normal(0.0, bump_std, wheels.shape)
    true_path = _integrate(actual, moved)
    odometry_path = _integrate(believed, wheels)
    return SquareRun(direction, true_path, odometry_path)


def estimate(runs_cw, runs_ccw, side: float, wheel_base: float) -> UMBmark:
    """E_d and E_b from the return errors of clockwise and counter-clockwise ``SquareRun``s (module doc)."""
    if not runs_cw or not runs_ccw:
        raise InputError("UMBmark needs at least one clockwise and one counter-clockwise run")
    cw = np.mean([r.return_error for r in runs_cw], axis=0)
    ccw = np.mean([r.return_error for r in runs_ccw], axis=0)
    alpha = (cw[0] + ccw[0]) / (-4.0 * side)
    beta = (cw[0] - ccw[0]) / (-4.0 * side)
    half = 0.5 * wheel_base
    if abs(beta) < 1e-12:
        E_d = 1.0
    else:
        R = 0.5 * side / np.sin(0.5 * beta)
        E_d = (R + half) / (R - half)
    E_b = (np.pi / 2) / (np.pi / 2 - alpha)
    return UMBmark(cw, ccw, float(alpha), float(beta), float(E_d), float(E_b))


def calibrate(
    actual: DifferentialDrive,
    nominal: DifferentialDrive,
    side: float,
    runs: int,
    rng: np.random.Generator | None = None,
    iterations: int = 2,
    **noise,
) -> tuple[DifferentialDrive, list[UMBmark]]:
    """Run UMBmark ``iterations`` times, each with the drive corrected by the previous estimates.

    Each round drives ``runs`` squares per direction with the current belief; its E_d, E_b estimates are the
    residual errors of that belief, so they multiply into it (E_d, E_b of the product drive). Returns the
    corrected drive and each round's result. ``noise`` goes to ``square_run`` (k, bump_rate, bump_std).
    """
    belief, results = nominal, []
    for _ in range(iterations):
        cw = [square_run(actual, belief, side, "cw", rng, **noise) for _ in range(runs)]
        ccw = [square_run(actual, belief, side, "ccw", rng, **noise) for _ in range(runs)]
        res = estimate(cw, ccw, side, belief.wheel_base)
        results.append(res)
        belief = DifferentialDrive(
            belief.wheel_base,
            belief.wheel_radius,
            belief.ticks_per_rev,
            E_d=belief.E_d * res.E_d,
            E_b=belief.E_b * res.E_b,
            exact=belief.exact,
        )
    return belief, results


def _integrate(drive: DifferentialDrive, wheels: np.ndarray) -> np.ndarray:
    poses = np.zeros((len(wheels) + 1, 3))
    for i, w in enumerate(wheels):
        poses[i + 1] = drive.f(poses[i], w)
    return poses
