"""Robust kernels rho(s) of a factor's chi-square s = e^T Omega e, for iteratively reweighted least squares.

A kernel replaces the cost s by rho(s) and weights the factor's normal equations by rho'(s) (g2o's
convention, with ``scale`` k the threshold on sqrt(s)): Huber rho = s for s <= k^2, 2 k sqrt(s) - k^2 beyond;
Cauchy rho = k^2 log(1 + s / k^2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import InputError

__all__ = ["KERNELS", "Kernel"]

KERNELS = ("huber", "cauchy")


@dataclass(frozen=True)
class Kernel:
    """A robust kernel ``name`` (``"huber"`` or ``"cauchy"``) with threshold ``scale`` k > 0 on sqrt(s)."""

    name: str
    scale: float

    def __post_init__(self):
        if self.name not in KERNELS:
            raise InputError(f"kernel must be one of {KERNELS}, got {self.name!r}")
        if not (np.isfinite(self.scale) and self.scale > 0):
            raise InputError(f"kernel scale must be positive and finite, got {self.scale!r}")

    def rho(self, s: np.ndarray) -> np.ndarray:
        """The robust cost of chi-squares ``s`` (E,)."""
        k2 = self.scale**2
        if self.name == "huber":
            return np.where(s <= k2, s, 2.0 * self.scale * np.sqrt(s) - k2)
        return k2 * np.log1p(s / k2)

    def weight(self, s: np.ndarray) -> np.ndarray:
        """rho'(s) (E,): the weight of each factor's normal equations."""
        k2 = self.scale**2
        if self.name == "huber":
            return np.where(s <= k2, 1.0, self.scale / np.sqrt(np.maximum(s, k2)))
        return 1.0 / (1.0 + s / k2)
