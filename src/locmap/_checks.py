"""Cheap validation where user data enters: shapes, finite values, symmetry.

These run in O(n^2) at most. Positive definiteness (O(n^3)) is checked only on request
(``Gaussian.check``), never inside an update.
"""

from __future__ import annotations

import numpy as np

from .errors import InputError


def as_vector(value, name: str, size: int | None = None) -> np.ndarray:
    """Return ``value`` as a finite float 1-D array, optionally of length ``size``."""
    a = np.asarray(value, dtype=float)
    if a.ndim != 1:
        raise InputError(f"{name} must be a 1-D array, got shape {a.shape}")
    if size is not None and a.shape[0] != size:
        raise InputError(f"{name} must have length {size}, got {a.shape[0]}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name} contains NaN or infinite values")
    return a


def as_matrix(value, name: str, shape: tuple[int | None, int | None] | None = None) -> np.ndarray:
    """Return ``value`` as a finite float 2-D array, optionally of ``shape`` (None matches any size)."""
    a = np.asarray(value, dtype=float)
    if a.ndim != 2:
        raise InputError(f"{name} must be a 2-D array, got shape {a.shape}")
    if shape is not None:
        for got, want in zip(a.shape, shape, strict=True):
            if want is not None and got != want:
                raise InputError(f"{name} must have shape {_fmt(shape)}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name} contains NaN or infinite values")
    return a


def as_covariance(value, name: str, size: int | None = None, rtol: float = 1e-8) -> np.ndarray:
    """Return ``value`` as a finite, square, symmetric float array of side ``size``.

    A scalar or 1-D array is not accepted: covariances are full ``(n, n)`` matrices.
    """
    a = as_matrix(value, name, (size, size))
    if a.shape[0] != a.shape[1]:
        raise InputError(f"{name} must be square, got shape {a.shape}")
    scale = max(float(np.max(np.abs(a))), 1e-300)
    if not np.allclose(a, a.T, rtol=0.0, atol=rtol * scale):
        raise InputError(f"{name} must be symmetric")
    return a


def as_noise(value, name: str, size: int | None = None) -> np.ndarray:
    """``as_covariance``, also taking a scalar variance for a one-dimensional noise (as ``[[value]]``).

    A scalar for a noise of dimension above one is refused: it could mean a variance or a standard deviation,
    and one for every component or the whole; write ``var * np.eye(k)``.
    """
    a = np.asarray(value, dtype=float) if np.ndim(value) == 0 else value
    if np.ndim(a) == 0:
        if size is not None and size != 1:
            raise InputError(
                f"{name} is a scalar but the noise is {size}-dimensional: give a ({size}, {size}) matrix, "
                f"e.g. var * np.eye({size})"
            )
        a = a.reshape(1, 1)
    return as_covariance(a, name, size)


def as_points(value, name: str, dim: int | None = None) -> np.ndarray:
    """Return ``value`` as a finite ``(N, dim)`` float array."""
    a = as_matrix(value, name, (None, dim))
    return a


def _fmt(shape) -> str:
    return "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
