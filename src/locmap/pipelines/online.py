"""Settings of what ``ekf-localization`` and ``ukf-localization`` estimate online beyond ``defaults``: the
command lag as a state (``locmap.localization.lag``) and the correlation time of the Gauss-Markov bearing
error (``SensorCalibration.bearing_bias_tau``). They join the platform profiles when those exist; until then
they are declared here, and ``lag`` (``defaults.LOCALIZATION``) is the lag's prior mean.

Defaults, from MR.CLAM Dataset7 (``evidence/cross_validation.py`` derives them per fold instead): the lag
is estimated about its prior 0.2 s with a 0.1 s spread, as a constant (one controller: from 0 with 0.3 s
the EKF's final lags of the ten robots of Dataset7 and Dataset1 span 0.219-0.271 s; a walk of 0.001 or
0.003 s/sqrt(s) frees the estimate from its early linearization but lets the final value wander, spans of
0.077 and 0.116 s); the bearing error's half structure function rises over 20-80 s
(``evidence/localization_errors.py``): 30 s.
"""

from __future__ import annotations

import math

from ..localization.calibration import CommandCalibration, SensorCalibration
from .base import Setting
from .defaults import sensor_calibration
from .kinds import NON_NEGATIVE

__all__ = ["ONLINE", "command_calibration", "estimates_lag", "online_sensor"]

ONLINE = (
    Setting(
        "lag_std",
        0.1,
        "s",
        "prior std of the command lag about `lag`: > 0 estimates it online as a state, 0 holds it fixed",
        NON_NEGATIVE,
    ),
    Setting(
        "lag_walk",
        0.0,
        "s/sqrt(s)",
        "random-walk density of the estimated command lag (0: a constant)",
        NON_NEGATIVE,
    ),
    Setting(
        "bearing_bias_tau",
        30.0,
        "s",
        "correlation time of the Gauss-Markov bearing error (std bearing_bias_std); 0: a constant bias",
        NON_NEGATIVE,
    ),
)


def estimates_lag(s: dict, commands: bool) -> bool:
    """Whether the lag is a filter state: calibrated velocity ``commands`` with a prior spread."""
    return bool(s["calibrate"] and commands and s["lag_std"] > 0)


def command_calibration(s: dict) -> CommandCalibration:
    """The command calibration's noise of the settings."""
    return CommandCalibration(tuple(s["scale_walk"]), s["bias_std"], s["bias_tau"], s["lag_walk"])


def online_sensor(s: dict) -> SensorCalibration:
    """The range-bearing calibration of the settings, its bearing error Gauss-Markov."""
    tau = s["bearing_bias_tau"] if s["bearing_bias_tau"] > 0 else math.inf
    return SensorCalibration(**{**sensor_calibration(s).__dict__, "bearing_bias_tau": tau})
