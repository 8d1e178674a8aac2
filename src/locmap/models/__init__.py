"""Models of how the world behaves: drives (motion models with input-space noise), sensors, a controller."""

from .._lazy import exports

__all__, __getattr__, __dir__ = exports(
    __name__,
    {
        "control": ("FeedbackLinearizing", "StraightLine"),
        "drives": (
            "Ackermann",
            "AckermannRedundant",
            "DifferentialDrive",
            "Mecanum",
            "OmniThree",
            "Synchro",
            "Tricycle",
        ),
        "motion": ("Unicycle", "velocity_increment", "wrap_heading"),
        "sensors": ("Bearing", "Position", "Range", "RangeBearing"),
        "sonar": ("SonarToPlane",),
    },
)
