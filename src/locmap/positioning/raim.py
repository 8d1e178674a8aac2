"""RAIM-style fault detection and exclusion for a pseudorange fix (snapshot residual test).

Detection: with whitened residuals e_i = r_i / sigma_i of the weighted fit over M pseudoranges and 4
unknowns, the statistic SSE = sum e_i^2 is chi-square with M - 4 degrees of freedom when the sigmas are right
and no pseudorange is faulty; the test fails when SSE exceeds the chi-square quantile at 1 - ``p_fa``
(Parkinson and Axelrad 1988; Kaplan and Hegarty, Understanding GPS, 2nd ed., 7.5). Exclusion: the pseudorange
whose removal leaves the smallest SSE (for a single fault the same as the largest normalized residual) is
removed and the test repeated on the rest, as long as a test remains possible (M - 1 - 4 >= 1).

With few satellites two of them can have residuals correlated to +-1 (six satellites leave 2 degrees of
freedom): a fault on either then looks the same and the snapshot test cannot tell which to remove. A second
code on another frequency (``check``: the L2 pseudoranges of the same satellites, corrected alike) separates
them where the fault is on one code: each candidate satellite i is scored by the stacked fit of the first
codes and the check codes without both of i's, with a receiver inter-frequency bias as a fifth unknown
(Jacobian rows [-e, 1, 0] and [-e, 1, 1]), and the candidate whose removal leaves the most probable SSE
(largest chi-square upper tail at its degrees of freedom) is excluded. Detection and the fix stay on the first
code.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2

from ..errors import InputError
from .fix import Fix, sigmas, weighted_fix
from .multilateration import multilaterate, pseudorange_jacobian, sagnac_rotated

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
    check=None,
) -> RaimFix:
    """``multilaterate`` with fault detection and up to ``max_exclusions`` exclusions (module docstring);
    ``p_fa`` the false-alarm probability of each test; ``check`` None or (pseudoranges, sigmas) ``(M,)`` of
    a second code of the same satellites (NaN: none) that picks the satellite to exclude."""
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
            if check is not None:
                cost = -_stacked_tail(s, rho, sig, check, trial, f.x, earth_rotation)
            if best is None or cost < best[0]:
                best = (cost, i, f)
        _, i, fix = best
        kept[i] = False
        excluded.append(int(i))


def _stacked_tail(s, rho, sig, check, kept, x0, earth_rotation) -> float:
    """The log of the chi-square upper tail of the SSE of the first codes ``kept`` and their satellites'
    check codes, fitted with [x, y, z, c b, inter-frequency bias] from ``x0`` (module docstring)."""
    rho2, sig2 = (np.asarray(a, dtype=float) for a in check)
    second = kept & np.isfinite(rho2)
    sat = np.concatenate([s[kept], s[second]])
    z = np.concatenate([rho[kept], rho2[second]])
    sz = np.concatenate([sig[kept], sig2[second]])
    on2 = np.r_[np.zeros(int(kept.sum())), np.ones(int(second.sum()))]
    if len(z) <= 5:
        return 0.0

    def residual(x):
        return z - np.linalg.norm(sagnac_rotated(sat, x, earth_rotation) - x[:3], axis=1) - x[3] - x[4] * on2

    def jacobian(x):
        return np.column_stack([pseudorange_jacobian(x, sagnac_rotated(sat, x, earth_rotation)), on2])

    f = weighted_fix(residual, jacobian, np.r_[x0, 0.0], sz, tol=1e-10, max_iter=20)
    return float(chi2.logsf(np.sum((f.residuals / sz) ** 2), len(z) - 5))
