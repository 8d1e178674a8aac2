"""RAIM-style fault detection and exclusion for a pseudorange fix (snapshot residual test).

Detection: with whitened residuals e_i = r_i / sigma_i of the weighted fit over M pseudoranges and 4
unknowns, the statistic SSE = sum e_i^2 is chi-square with M - 4 degrees of freedom when the sigmas are right
and no pseudorange is faulty; the test fails when SSE exceeds the chi-square quantile at 1 - ``p_fa``
(Parkinson and Axelrad 1988; Kaplan and Hegarty, Understanding GPS, 2nd ed., 7.5). Exclusion: the pseudorange
whose removal leaves the smallest SSE (for a single fault the same as the largest normalized residual) is
removed and the test repeated on the rest, as long as a test remains possible (M - 1 - 4 >= 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2

from ..errors import InputError
from .fix import Fix, sigmas
from .multilateration import multilaterate

__all__ = ["RaimFix", "raim_fix"]


@dataclass(frozen=True)
class RaimFix:
    """The fix over the ``kept`` pseudoranges ``(M,)``, the indices ``excluded`` in the order removed, the
    final test ``statistic`` (SSE of whitened residuals) against its ``threshold``, and whether it ``passed``
    (False also when no pseudorange could be excluded any more)."""

    fix: Fix
    kept: np.ndarray
    excluded: tuple[int, ...]
    statistic: float
    threshold: float
    passed: bool


def raim_fix(
    satellites,
    pseudoranges,
    sigma,
    *,
    p_fa: float = 1e-3,
    max_exclusions: int = 1,
    x0=None,
    earth_rotation: bool = True,
) -> RaimFix:
    """``multilaterate`` with fault detection and up to ``max_exclusions`` exclusions (module docstring);
    ``p_fa`` the false-alarm probability of each test."""
    if not 0.0 < p_fa < 1.0:
        raise InputError(f"p_fa must be in (0, 1), got {p_fa}")
    if max_exclusions < 0:
        raise InputError(f"max_exclusions must be >= 0, got {max_exclusions}")
    s = np.asarray(satellites, dtype=float)
    rho = np.asarray(pseudoranges, dtype=float)
    sig = sigmas(sigma, len(rho))
    kept = np.ones(len(rho), dtype=bool)

    def fit(mask, start):
        return multilaterate(s[mask], rho[mask], sig[mask], x0=start, earth_rotation=earth_rotation)

    fix = fit(kept, x0)
    excluded: list[int] = []
    while True:
        m = int(kept.sum())
        sse = float(np.sum((fix.residuals / sig[kept]) ** 2))
        if m <= 4:
            return RaimFix(fix, kept, tuple(excluded), sse, np.inf, False)
        threshold = float(chi2.ppf(1.0 - p_fa, m - 4))
        if sse <= threshold:
            return RaimFix(fix, kept, tuple(excluded), sse, threshold, True)
        if len(excluded) >= max_exclusions or m - 1 <= 4:
            return RaimFix(fix, kept, tuple(excluded), sse, threshold, False)
        best = None
        for i in np.flatnonzero(kept):
            trial = kept.copy()
            trial[i] = False
            f = fit(trial, fix.x)
            cost = float(np.sum((f.residuals / sig[trial]) ** 2))
            if best is None or cost < best[0]:
                best = (cost, i, f)
        _, i, fix = best
        kept[i] = False
        excluded.append(int(i))
