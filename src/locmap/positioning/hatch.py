"""Carrier-smoothed code: the Hatch filter (Hatch 1982), per satellite, with resets at cycle slips and gaps.

With code P_k [m] and carrier phase Phi_k [cycles] of wavelength lambda, the smoothed code is
P_s,k = P_k / n_k + (n_k - 1) / n_k (P_s,k-1 + lambda (Phi_k - Phi_k-1)), n_k = min(n_k-1 + 1, window):
the average of code-minus-carrier over the last n_k epochs carried forward by the (far less noisy) carrier.
While n grows it is that exact average (error variance sigma^2 / n for white code noise sigma and exact
carrier); at n = window it is an exponential filter with variance sigma^2 / (2 window - 1). The ionosphere
moves code and carrier in opposite directions, so the smoothed code lags by about 2 dI/dt (window - 1) epochs:
keep the window to minutes. A filter restarts (n = 1) where the code or phase is missing, where ``slip`` marks
a possible cycle slip (RINEX loss-of-lock bit 0), and where the code departs from the prediction by more than
``max_jump`` metres (a slip the receiver did not flag).
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError

__all__ = ["hatch_smooth"]


def hatch_smooth(code, phase, wavelength, *, window: int = 10, slip=None, max_jump: float = 30.0):
    """Smoothed code ``(N, K)`` [m] and the number of epochs averaged ``(N, K)`` (0 where no code) of
    ``code`` ``(N, K)`` [m] and ``phase`` ``(N, K)`` [cycles] (NaN: missing) at ``wavelength`` [m] (scalar or
    ``(K,)``); ``slip`` ``(N, K)`` bool restarts a filter (module docstring)."""
    p = np.asarray(code, dtype=float)
    phi = np.asarray(phase, dtype=float)
    if p.ndim != 2 or phi.shape != p.shape:
        raise InputError(f"code and phase must be (N, K) arrays of one shape, got {p.shape} and {phi.shape}")
    if int(window) < 1:
        raise InputError(f"window must be at least 1, got {window}")
    lam = np.broadcast_to(np.asarray(wavelength, dtype=float), p.shape[1:])
    slips = np.zeros(p.shape, dtype=bool) if slip is None else np.asarray(slip, dtype=bool)
    if slips.shape != p.shape:
        raise InputError(f"slip must have shape {p.shape}, got {slips.shape}")
    out = np.full(p.shape, np.nan)
    count = np.zeros(p.shape, dtype=np.int64)
    smooth = np.full(p.shape[1], np.nan)
    n = np.zeros(p.shape[1], dtype=np.int64)
    last_phase = np.full(p.shape[1], np.nan)
    for k in range(p.shape[0]):
        have = np.isfinite(p[k]) & np.isfinite(phi[k])
        predicted = smooth + lam * (phi[k] - last_phase)
        keep = have & (n > 0) & ~slips[k] & (np.abs(p[k] - predicted) <= max_jump)
        n = np.where(keep, np.minimum(n + 1, window), np.where(have, 1, 0))
        m = np.maximum(n, 1)
        smooth = np.where(keep, p[k] / m + (m - 1) / m * predicted, np.where(have, p[k], np.nan))
        last_phase = np.where(have, phi[k], np.nan)
        code_only = np.isfinite(p[k]) & ~have
        out[k] = np.where(code_only, p[k], smooth)
        count[k] = np.where(code_only, 1, n)
    return out, count
