"""locmap: mobile-robot localization and mapping."""

from . import data, evaluation, geometry, models
from .data import Recording, Trajectory
from .errors import FormatError, GeometryError, InputError, LocmapError, SettingsError
from .estimation import ekf, kalman, ukf
from .estimation.gaussian import Gaussian, UpdateInfo

__version__ = "0.1.0"

__all__ = [
    "FormatError",
    "Gaussian",
    "GeometryError",
    "InputError",
    "LocmapError",
    "Recording",
    "SettingsError",
    "Trajectory",
    "UpdateInfo",
    "__version__",
    "data",
    "ekf",
    "evaluation",
    "geometry",
    "kalman",
    "models",
    "ukf",
]
