"""Angles: wrapping to [-pi, pi), differences, and circular statistics of headings."""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ._arrays import batch_shape, scalars

__all__ = ["TWO_PI", "angle_diff", "circular_mean", "circular_std", "wrap"]

TWO_PI = 2.0 * np.pi


def wrap(angle):
    """Wrap angles [rad] to [-pi, pi), elementwise.

    The floating-point remainder can round up to exactly 2 pi for inputs a hair below an odd multiple of
    -pi; those land on -pi, so the result never equals +pi.
    """
    r = (np.asarray(angle, dtype=float) + np.pi) % TWO_PI - np.pi
    return np.where(r >= np.pi, r - TWO_PI, r)[()]  # [()]: a scalar in, a numpy scalar out


def angle_diff(a, b):
    """The signed difference a - b [rad], wrapped to [-pi, pi), elementwise with broadcasting."""
    return wrap(np.asarray(a, dtype=float) - np.asarray(b, dtype=float))


def circular_mean(angles, weights=None, axis=None):
    """Mean direction atan2(sum w sin a, sum w cos a) [rad] in [-pi, pi), over ``axis`` (all when None).

    ``weights`` (non-negative, broadcastable to ``angles``) default to equal. Where the resultant vanishes the
    mean is undefined and 0 is returned.
    """
    s, c, _ = _resultant(angles, weights, axis)
    return wrap(np.arctan2(s, c))


def circular_std(angles, weights=None, axis=None):
    """Circular standard deviation sqrt(-2 ln R) [rad] over ``axis``, R the mean resultant length in [0, 1].

    For concentrated data it approaches the ordinary standard deviation of the (unwrapped) angles; it is
    infinite when R = 0 (directions spread evenly around the circle).
    """
    s, c, total = _resultant(angles, weights, axis)
    R = np.clip(np.hypot(s, c) / total, 0.0, 1.0)
    with np.errstate(divide="ignore"):
        return np.sqrt(-2.0 * np.log(R))


def _resultant(angles, weights, axis):
    """(sum w sin a, sum w cos a, sum w) over ``axis``."""
    a = scalars(angles, "angles")
    if a.size == 0:
        raise InputError("angles must not be empty")
    if weights is None:
        w = np.ones_like(a)
    else:
        w = scalars(weights, "weights")
        if batch_shape("weights", a.shape, w.shape) != a.shape:
            raise InputError(f"weights of shape {w.shape} do not broadcast to angles of shape {a.shape}")
        if np.any(w < 0) or not np.all(np.isfinite(w)):
            raise InputError("weights must be finite and non-negative")
        w = np.broadcast_to(w, a.shape)
    try:
        total = np.sum(w, axis=axis)
    except (np.exceptions.AxisError, TypeError):
        raise InputError(f"axis {axis!r} is not valid for angles of shape {a.shape}") from None
    if np.any(total <= 0):
        raise InputError("weights must not all be zero")
    return np.sum(w * np.sin(a), axis=axis), np.sum(w * np.cos(a), axis=axis), total
