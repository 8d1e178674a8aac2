"""Angles: wrapping to [-pi, pi)."""

from __future__ import annotations

import numpy as np


def wrap(angle):
    """Wrap angles [rad] to [-pi, pi), elementwise."""
    return (np.asarray(angle, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi
