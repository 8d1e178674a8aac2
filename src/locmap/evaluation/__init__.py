"""Evaluation: trajectory errors with alignment (APE/ATE, RPE) and filter consistency (NEES, NIS)."""

from .align import Alignment, align, se2_alignment, umeyama
from .consistency import (
    ConsistencyReport,
    average_over_runs,
    chi2_interval,
    consistency,
    fraction_within,
    nees_series,
    nis_series,
)
from .metrics import ErrorResult, ape, evaluate, heading_errors, rpe, statistics

__all__ = [
    "Alignment",
    "ConsistencyReport",
    "ErrorResult",
    "align",
    "ape",
    "average_over_runs",
    "chi2_interval",
    "consistency",
    "evaluate",
    "fraction_within",
    "heading_errors",
    "nees_series",
    "nis_series",
    "rpe",
    "se2_alignment",
    "statistics",
    "umeyama",
]
