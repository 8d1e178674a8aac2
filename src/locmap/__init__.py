"""locmap: mobile-robot localization and mapping."""

from .errors import FormatError, GeometryError, InputError, LocmapError, SettingsError
from .estimation.gaussian import Gaussian, UpdateInfo

__version__ = "0.1.0"

__all__ = [
    "FormatError",
    "Gaussian",
    "GeometryError",
    "InputError",
    "LocmapError",
    "SettingsError",
    "UpdateInfo",
    "__version__",
]
