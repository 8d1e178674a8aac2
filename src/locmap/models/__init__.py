"""Models of how the world behaves: drives (motion models with input-space noise), sensors, a controller."""

from .control import FeedbackLinearizing, StraightLine
from .drives import Ackermann, AckermannRedundant, DifferentialDrive, Mecanum, OmniThree, Synchro, Tricycle
from .motion import Unicycle, velocity_increment, wrap_heading
from .sensors import Bearing, Position, Range, RangeBearing
from .sonar import SonarToPlane

__all__ = [
    "Ackermann",
    "AckermannRedundant",
    "Bearing",
    "DifferentialDrive",
    "FeedbackLinearizing",
    "Mecanum",
    "OmniThree",
    "Position",
    "Range",
    "RangeBearing",
    "SonarToPlane",
    "StraightLine",
    "Synchro",
    "Tricycle",
    "Unicycle",
    "velocity_increment",
    "wrap_heading",
]
