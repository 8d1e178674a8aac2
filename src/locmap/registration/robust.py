"""Weights of matched pairs in ICP: distance gating happens at the match, then trimming or a robust loss.

Iteratively reweighted least squares: with a loss rho, each residual r gets the weight w(r) = rho'(r) / r of
the current iterate, and the step minimizes sum w_i r_i^2. With scale c:

- Huber: w = 1 for |r| <= c, else c / |r|;
- Cauchy: w = 1 / (1 + (r / c)^2);
- Geman-McClure: w = 1 / (1 + (r / c)^2)^2 (rho = (r^2 / 2) / (1 + (r / c)^2)), which redescends faster.

The scale defaults to ``DEFAULT_SCALE[loss]`` times a robust sigma of the current residuals, 1.4826
times their median absolute value: 1.345 and 2.3849 are Huber's and Cauchy's 95 %-efficiency constants for
Gaussian residuals; Geman-McClure takes Cauchy's. Trimming (Chetverikov's
trimmed ICP) keeps the fraction ``trim`` of the pairs with the smallest |r| at weight 1 and drops the rest.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError

__all__ = ["DEFAULT_SCALE", "LOSSES", "check_robust", "pair_weights"]

LOSSES = (None, "huber", "cauchy", "geman_mcclure")
DEFAULT_SCALE = {"huber": 1.345, "cauchy": 2.3849, "geman_mcclure": 2.3849}


def pair_weights(r, loss: str | None = None, scale: float | None = None, trim: float = 1.0) -> np.ndarray:
    """Weights ``(m,)`` in [0, 1] of residuals ``r`` ``(m,)`` (see the module docstring)."""
    a = np.abs(np.asarray(r, dtype=float))
    w = np.ones_like(a)
    if trim < 1.0:
        keep = max(1, int(np.ceil(trim * len(a))))
        w[np.argsort(a, kind="stable")[keep:]] = 0.0
    if loss is None:
        return w
    if scale is None:
        sigma = 1.4826 * float(np.median(a[w > 0])) if np.any(w > 0) else 0.0
        scale = DEFAULT_SCALE[loss] * sigma
    if not scale > 0.0:
        return w
    u = a / scale
    if loss == "huber":
        return w * np.minimum(1.0, 1.0 / np.maximum(u, 1e-300))
    if loss == "cauchy":
        return w / (1.0 + u * u)
    return w / (1.0 + u * u) ** 2


def check_robust(loss, loss_scale, trim) -> None:
    """InputError naming the argument for an unknown loss, a non-positive scale or a trim outside (0, 1]."""
    if loss not in LOSSES:
        raise InputError(f"loss must be one of {LOSSES}, got {loss!r}")
    if loss_scale is not None and not float(loss_scale) > 0.0:
        raise InputError(f"loss_scale must be positive, got {loss_scale!r}")
    if not 0.0 < float(trim) <= 1.0:
        raise InputError(f"trim must be in (0, 1], got {trim!r}")
