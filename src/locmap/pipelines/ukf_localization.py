"""ukf-localization: the settings and loop of ekf-localization with the unscented Kalman filter.

Input noise is propagated by augmenting the sigma points with it (``locmap.estimation.ukf``); no Jacobian is
used. Smoothing is the EKF's (``smooth`` is refused here).
"""

from __future__ import annotations

from .base import Pipeline
from .defaults import LOCALIZATION
from .ekf_localization import run_localization
from .monitoring import FAULTS, HEALTH
from .online import ONLINE

__all__ = ["PIPELINE"]

PIPELINE = Pipeline(
    "ukf-localization",
    "UKF against the known landmark map, commands calibrated online, NIS-gated range-bearing updates",
    settings=LOCALIZATION + ONLINE + HEALTH + FAULTS,
    run=run_localization("ukf"),
)
