"""Models of how the world behaves: drives (motion models with input-space noise) and sensors."""

from .drives import Ackermann, AckermannRedundant, DifferentialDrive, Mecanum, OmniThree, Synchro, Tricycle
from .motion import Unicycle, velocity_increment, wrap_heading
from .sensors import Bearing, Position, Range, RangeBearing

__all__ = [
    "Ackermann",
    "AckermannRedundant",
    "Bearing",
    "DifferentialDrive",
    "Mecanum",
    "OmniThree",
    "Position",
    "Range",
    "RangeBearing",
    "Synchro",
    "Tricycle",
    "Unicycle",
    "velocity_increment",
    "wrap_heading",
]
