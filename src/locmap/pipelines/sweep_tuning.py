"""Noise tuning over a sweep: the setting combination whose readings' NIS matches its chi-square expectation.

For a filter whose noise is right, a reading's NIS nu^T S^-1 nu is chi2(k) (k the measurement dimension), so
the median of a run's NIS is chi2(k)'s median (1.386 for k = 2). The median, not the mean, because it ignores
the outliers of real data and the truncation of a validation gate. Each combination scores
|ln(median NIS / chi2 median)|, averaged over its runs' medians (``nis_median`` of metrics.json); the smallest
wins. One number cannot tell which of several noise terms is off (a larger range noise and a smaller bearing
noise can give the same NIS): sweep the terms one at a time, or several and read the table.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from scipy.stats import chi2

from ..atomic import write_text
from ..errors import SettingsError


def nis_tuning(rows: list[dict], swept: list[str], dof: int = 2) -> list[dict]:
    """Every combination of ``swept`` with its runs' mean ``nis_median``, the expectation and the score,
    best first."""
    if dof < 1:
        raise SettingsError(f"--nis-dof must be at least 1, got {dof}")
    expected = float(chi2.median(dof))
    groups: dict[str, list[float]] = {}
    for r in rows:
        v = r.get("nis_median")
        if r.get("status") == "ok" and isinstance(v, int | float) and math.isfinite(v) and v > 0:
            groups.setdefault(json.dumps({k: r[k] for k in swept}), []).append(float(v))
    if not groups:
        raise SettingsError("no run of the sweep reports nis_median: this pipeline gives no NIS to tune by")
    scored = [
        {
            "settings": json.loads(key),
            "runs": len(v),
            "nis_median": float(np.mean(v)),
            "expected": expected,
            "score": abs(math.log(float(np.mean(v)) / expected)),
        }
        for key, v in groups.items()
    ]
    return sorted(scored, key=lambda s: s["score"])


def write_tuning(scored: list[dict], out: Path) -> Path:
    """tuning.json: the scored combinations, best first."""
    write_text(out / "tuning.json", json.dumps(scored, indent=2) + "\n")
    return out / "tuning.json"
