"""Models of how the world behaves: drives (motion models with input-space noise), sensors, a controller."""

from .._lazy import exports
from . import drives as _drives

__all__, __getattr__, __dir__ = exports(
    __name__,
    {
        "control": ("FeedbackLinearizing", "StraightLine"),
        "drives": tuple(_drives.__all__),
        "motion": ("Unicycle", "velocity_increment", "wrap_heading"),
        "sensors": ("Bearing", "Position", "Range", "RangeBearing"),
        "sonar": ("SonarToPlane",),
    },
)
