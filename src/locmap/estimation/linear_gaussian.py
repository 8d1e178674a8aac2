"""The linear Gauss-Markov model (12.2)-(12.4), a constant-velocity instance, and its simulation.

x_{k+1} = F x_k + B u_k + w_k,   w_k ~ N(0, Q)      (12.2a)
z_k     = H x_k + v_k,           v_k ~ N(0, R)      (12.2b)
x_0 ~ N(x0, P0), with w, v and x_0 mutually independent (12.3)-(12.4).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import as_matrix, as_noise
from ..errors import InputError
from .gaussian import Gaussian

__all__ = ["LinearGaussianModel", "constant_velocity", "simulate"]


def __dir__() -> list[str]:
    """Only the API (``__all__``) for ``dir()`` and tab completion, not the imported names."""
    return list(__all__)


@dataclass(frozen=True)
class LinearGaussianModel:
    """The matrices of (12.2): F ``(n, n)``, H ``(k, n)``, Q ``(n, n)``, R ``(k, k)``, optional B ``(n, m)``.

    Construction checks shapes, finite values and symmetry of Q and R.
    """

    F: np.ndarray
    H: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    B: np.ndarray | None = None

    def __post_init__(self):
        F = as_matrix(self.F, "F")
        n = F.shape[0]
        F = as_matrix(F, "F", (n, n))
        H = as_matrix(self.H, "H", (None, n))
        object.__setattr__(self, "F", F)
        object.__setattr__(self, "H", H)
        object.__setattr__(self, "Q", as_noise(self.Q, "Q", n))
        object.__setattr__(self, "R", as_noise(self.R, "R", H.shape[0]))
        if self.B is not None:
            object.__setattr__(self, "B", as_matrix(self.B, "B", (n, None)))

    @property
    def state_dim(self) -> int:
        return self.F.shape[0]

    @property
    def measurement_dim(self) -> int:
        return self.H.shape[0]

    @property
    def input_dim(self) -> int:
        """Length of the input u (0 without B)."""
        return 0 if self.B is None else self.B.shape[1]


def constant_velocity(dim: int = 2, dt: float = 1.0, q: float = 0.1, r: float = 1.0) -> LinearGaussianModel:
    """A target moving at nearly constant velocity in ``dim`` axes, seen by a noisy position sensor.

    State ``[p_1..p_dim, v_1..v_dim]`` (m, m/s); measurement the position (m). The acceleration is continuous
    white noise of power spectral density ``q`` (m^2/s^3), which over a step ``dt`` (s) gives per axis
    Q = q [[dt^3/3, dt^2/2], [dt^2/2, dt]]. ``r`` is the standard deviation of each position coordinate (m),
    R = r^2 I.
    """
    if not isinstance(dim, int | np.integer) or dim < 1:
        raise InputError(f"dim must be a positive integer, got {dim!r}")
    for name, value, strict in (("dt", dt, True), ("q", q, False), ("r", r, True)):
        if not np.isfinite(value) or value < 0 or (strict and value == 0):
            raise InputError(f"{name} must be {'positive' if strict else 'non-negative'}, got {value!r}")
    I = np.eye(dim)
    Z = np.zeros((dim, dim))
    F = np.block([[I, dt * I], [Z, I]])
    H = np.hstack([I, Z])
    Q = q * np.block([[dt**3 / 3.0 * I, dt**2 / 2.0 * I], [dt**2 / 2.0 * I, dt * I]])
    return LinearGaussianModel(F, H, Q, r**2 * np.eye(dim))


def simulate(model: LinearGaussianModel, x0_belief: Gaussian, steps: int, rng: np.random.Generator, us=None):
    """Draw one run of (12.2)-(12.4): ``(x_true (N, n), z (N, k))`` for N = ``steps``.

    x_0 is drawn from ``x0_belief``, then x_{k+1} = F x_k + B u_k + w_k and z_k = H x_k + v_k. ``us`` is
    ``(N - 1, m)``: row k drives the transition from step k to k + 1. Noise comes only from ``rng``.
    """
    if not isinstance(model, LinearGaussianModel):
        raise InputError(f"model must be a LinearGaussianModel, got {type(model).__name__}")
    if not isinstance(x0_belief, Gaussian) or x0_belief.dim != model.state_dim:
        raise InputError(f"x0_belief must be a Gaussian of dimension {model.state_dim}")
    if not isinstance(rng, np.random.Generator):
        raise InputError("rng must be a numpy.random.Generator")
    if not isinstance(steps, int | np.integer) or steps < 1:
        raise InputError(f"steps must be a positive integer, got {steps!r}")
    n, k = model.state_dim, model.measurement_dim
    drive = np.zeros((steps - 1, n))
    if us is not None:
        if model.B is None:
            raise InputError("us was given but the model has no B")
        drive = as_matrix(us, "us", (steps - 1, model.input_dim)) @ model.B.T
    x0 = x0_belief.mean + _sqrt_psd(x0_belief.cov, "x0_belief.cov") @ rng.standard_normal(n)
    w = rng.standard_normal((steps - 1, n)) @ _sqrt_psd(model.Q, "Q").T + drive
    v = rng.standard_normal((steps, k)) @ _sqrt_psd(model.R, "R").T
    x = np.empty((steps, n))
    x[0] = x0
    F = model.F
    for i in range(1, steps):
        x[i] = F @ x[i - 1] + w[i - 1]
    return x, x @ model.H.T + v


def _sqrt_psd(A: np.ndarray, name: str) -> np.ndarray:
    """A square root L with L L^T = A of a symmetric positive semi-definite A."""
    vals, vecs = np.linalg.eigh(A)
    if vals[0] < -1e-10 * max(1.0, abs(vals[-1])):
        raise InputError(f"{name} must be positive semi-definite")
    return vecs * np.sqrt(np.clip(vals, 0.0, None))
