"""Shape checks for batched geometry arrays: cheap, where user data enters, with the argument's name."""

from __future__ import annotations

import numpy as np

from ..errors import InputError


def last_axis(value, name: str, size: int) -> np.ndarray:
    """Return ``value`` as a float array of shape ``(..., size)``."""
    a = _as_float(value, name)
    if a.ndim == 0 or a.shape[-1] != size:
        raise InputError(f"{name} must have shape (..., {size}), got {a.shape}")
    return a


def last_two_axes(value, name: str, rows: int, cols: int) -> np.ndarray:
    """Return ``value`` as a float array of shape ``(..., rows, cols)``."""
    a = _as_float(value, name)
    if a.ndim < 2 or a.shape[-2:] != (rows, cols):
        raise InputError(f"{name} must have shape (..., {rows}, {cols}), got {a.shape}")
    return a


def scalars(value, name: str) -> np.ndarray:
    """Return ``value`` as a float array (any shape: a batch of scalars)."""
    return _as_float(value, name)


def batch_shape(name: str, *shapes: tuple[int, ...]) -> tuple[int, ...]:
    """The broadcast of ``shapes`` (leading batch axes), or InputError naming ``name``."""
    try:
        return np.broadcast_shapes(*shapes)
    except ValueError:
        raise InputError(f"{name}: batch shapes {', '.join(map(str, shapes))} do not broadcast") from None


def _as_float(value, name: str) -> np.ndarray:
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a numeric array") from None
