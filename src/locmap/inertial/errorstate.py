"""The 15-state error model of the strapdown INS in the ENU frame, and its measurement models.

Error state, in this order: dx = [dp (3), dv (3), phi (3), dba (3), dbg (3)], with the true state
p = p_hat + dp, v = v_hat + dv, C_b^n = exp([phi x]) C_hat (phi: attitude error in n), b_a = b_a_hat + dba,
b_g = b_g_hat + dbg. The IMU reads f~ = f + b_a + n_a and omega~ = omega_ib + b_g + n_g; each bias is a
first-order Gauss-Markov process b_dot = -b / tau + w (tau = inf: a random walk).

Linearizing the mechanization (``mechanization``) gives dx_dot = F dx + G n, n = [n_a, n_g, w_a, w_g]:

    dp_dot = dv
    dv_dot = -2 [omega_ie x] dv - [(C f) x] phi - C dba - C n_a
    phi_dot = -[omega_ie x] phi - C dbg - C n_g
    dba_dot = -dba / tau_a + w_a,   dbg_dot = -dbg / tau_g + w_g

(the gravity gradient, ~3e-6 s^-2, is left out). Measurement models return the prediction h(x_hat) and its
Jacobian H = dh / d(dx).
"""

from __future__ import annotations

import numpy as np

from ..geometry import so3
from .kernels import rodrigues
from .mechanization import NavState

__all__ = [
    "body_velocity",
    "discretize",
    "error_dynamics",
    "inject",
    "inject_all",
    "noise_input",
    "position",
    "rotation",
    "skew",
    "velocity",
]

N_STATES = 15
P, V, PHI, BA, BG = (slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12), slice(12, 15))
LABELS = tuple(
    f"{name}_{axis}" for name in ("p", "v", "phi", "ba", "bg") for axis in ("x", "y", "z")
)  # p, v, phi in ENU (x = east); biases in the body frame


def error_dynamics(R, f_nav, omega_ie, tau_a: float = np.inf, tau_g: float = np.inf):
    """F (..., 15, 15) of dx_dot = F dx at attitudes ``R`` (..., 3, 3) = C_b^n and specific forces in n
    ``f_nav`` (..., 3); vectorized over the leading axes (one epoch or a block's sub-steps)."""
    R = np.asarray(R, dtype=float)
    F = np.zeros(R.shape[:-2] + (N_STATES, N_STATES))
    F[..., P, V] = np.eye(3)
    F[..., V, V] = -2.0 * skew(omega_ie)
    F[..., V, PHI] = -so3.hat(f_nav)
    F[..., V, BA] = -R
    F[..., PHI, PHI] = -skew(omega_ie)
    F[..., PHI, BG] = -R
    F[..., BA, BA] = -np.eye(3) / tau_a
    F[..., BG, BG] = -np.eye(3) / tau_g
    return F


def noise_input(R):
    """G (..., 15, 12) of the white noises [n_a, n_g, w_a, w_g] in dx_dot at attitudes R (..., 3, 3)."""
    R = np.asarray(R, dtype=float)
    G = np.zeros(R.shape[:-2] + (N_STATES, 12))
    G[..., V, 0:3] = -R
    G[..., PHI, 3:6] = -R
    G[..., BA, 6:9] = np.eye(3)
    G[..., BG, 9:12] = np.eye(3)
    return G


def discretize(F, G, Qc, dt):
    """(Phi, Qd) over ``dt`` [s] (scalar or (...,)): Phi = I + F dt + (F dt)^2 / 2 and the trapezoid
    Qd = (Phi G Qc G^T Phi^T + G Qc G^T) dt / 2 of the integral of Phi(s) G Qc G^T Phi(s)^T."""
    dt = np.asarray(dt, dtype=float)[..., None, None]
    Fd = F * dt
    Phi = np.eye(F.shape[-1]) + Fd + 0.5 * Fd @ Fd
    GQG = G @ Qc @ np.swapaxes(G, -1, -2)
    Qd = 0.5 * (Phi @ GQG @ np.swapaxes(Phi, -1, -2) + GQG) * dt
    return Phi, 0.5 * (Qd + np.swapaxes(Qd, -1, -2))


def inject(state: NavState, ba, bg, dx):
    """(NavState, ba, bg) with the error ``dx`` (15,) folded in: p + dp, v + dv, exp(phi) C, b + db."""
    R = rotation(dx[PHI]) @ state.R
    return NavState._trusted(state.p + dx[P], state.v + dx[V], R), ba + dx[BA], bg + dx[BG]


def inject_all(p, v, R, ba, bg, dx):
    """``inject`` over N epochs at once: arrays (N, 3), R (N, 3, 3), dx (N, 15); returns the five arrays."""
    return p + dx[:, P], v + dx[:, V], so3.exp(dx[:, PHI]) @ R, ba + dx[:, BA], bg + dx[:, BG]


def skew(v) -> np.ndarray:
    """[v x] (3, 3) of one vector (3,): ``so3.hat`` for one vector, in the filter's inner loop."""
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def rotation(phi) -> np.ndarray:
    """exp([phi x]) (3, 3) of one rotation vector (Rodrigues, compiled: ``kernels.rodrigues``)."""
    return rodrigues(np.asarray(phi, dtype=float))


def position(state: NavState, lever_b):
    """Position of a point (a GNSS antenna) at lever arm ``lever_b`` (3,) [m, body]: h = p + C l, and
    H: dh/ddp = I, dh/dphi = -[(C l) x]."""
    Cl = state.R @ lever_b
    H = np.zeros((3, N_STATES))
    H[:, P] = np.eye(3)
    H[:, PHI] = -skew(Cl)
    return state.p + Cl, H


def velocity(state: NavState, lever_b, omega_b):
    """Velocity [m/s, n] of a point at lever arm ``lever_b``, for bias-corrected body rate ``omega_b``:
    h = v + C (omega x l) (the Earth-rate term, < 1e-4 l, left out), and
    H: dh/ddv = I, dh/dphi = -[(C (omega x l)) x], dh/ddbg = C [l x] (omega = omega~ - b_g)."""
    Cwl = state.R @ np.cross(omega_b, lever_b)
    H = np.zeros((3, N_STATES))
    H[:, V] = np.eye(3)
    H[:, PHI] = -skew(Cwl)
    H[:, BG] = state.R @ skew(lever_b)
    return state.v + Cwl, H


def body_velocity(state: NavState, R_body_vehicle, rows=(1, 2)):
    """Velocity in the vehicle frame v^v = R_bv^T C^T v, components ``rows`` (the non-holonomic constraint
    holds the lateral and vertical ones, 1 and 2, at zero), and H: dh/ddv = R_bv^T C^T,
    dh/dphi = R_bv^T C^T [v x]."""
    A = R_body_vehicle.T @ state.R.T
    H = np.zeros((3, N_STATES))
    H[:, V] = A
    H[:, PHI] = A @ skew(state.v)
    rows = list(rows)
    return (A @ state.v)[rows], H[rows]
