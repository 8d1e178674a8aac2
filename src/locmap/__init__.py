"""locmap: mobile-robot localization and mapping.

``import locmap as lm`` is light: the subpackages (``lm.models``, ``lm.localization``, ...) and the names
below are imported on first use (``_lazy.exports``), so the command line starts without numpy.
"""

from ._lazy import exports
from .errors import FormatError, GeometryError, InputError, LocmapError, SettingsError

__version__ = "0.1.0"

__all__, __getattr__, __dir__ = exports(
    __name__,
    {
        "data": ("data",),
        "estimation": ("estimation",),
        "evaluation": ("evaluation",),
        "geometry": ("geometry",),
        "localization": ("localization",),
        "mapping": ("mapping",),
        "models": ("models",),
        "odometry": ("odometry",),
        "positioning": ("positioning",),
        "registration": ("registration",),
        "slam": ("slam",),
        "estimation.ekf": ("ekf", "FunctionModel"),
        "estimation.filters": ("EKF", "UKF"),
        "estimation.kalman": ("kalman", "KalmanFilter"),
        "estimation.pf": ("pf",),
        "estimation.ukf": ("ukf",),
        "estimation.gaussian": ("Gaussian", "UpdateInfo"),
        "data.recording": ("Recording",),
        "data.trajectory": ("Trajectory",),
    },
)
__all__ += ["FormatError", "GeometryError", "InputError", "LocmapError", "SettingsError", "__version__"]
