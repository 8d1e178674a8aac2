"""locmap: mobile-robot localization and mapping.

``import locmap as lm`` is light: the subpackages (``lm.models``, ``lm.localization``, ...) and the names
below are imported on first use (PEP 562 module ``__getattr__``), so the command line starts without numpy.
"""

from __future__ import annotations

import importlib

from .errors import FormatError, GeometryError, InputError, LocmapError, SettingsError

__version__ = "0.1.0"

# name -> the module that defines it (a module itself when the name is its last component)
_LAZY = {
    "data": ".data",
    "estimation": ".estimation",
    "evaluation": ".evaluation",
    "geometry": ".geometry",
    "localization": ".localization",
    "models": ".models",
    "odometry": ".odometry",
    "positioning": ".positioning",
    "slam": ".slam",
    "ekf": ".estimation.ekf",
    "kalman": ".estimation.kalman",
    "ukf": ".estimation.ukf",
    "Gaussian": ".estimation.gaussian",
    "UpdateInfo": ".estimation.gaussian",
    "Recording": ".data.recording",
    "Trajectory": ".data.trajectory",
}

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
    "estimation",
    "evaluation",
    "geometry",
    "kalman",
    "localization",
    "models",
    "odometry",
    "positioning",
    "slam",
    "ukf",
]


def __getattr__(name: str):
    try:
        where = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'locmap' has no attribute {name!r}") from None
    module = importlib.import_module(where, __name__)
    value = module if where.endswith("." + name) else getattr(module, name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
