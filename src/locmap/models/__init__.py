"""Models of how the world behaves: drives (motion models with input-space noise) and sensors."""

from .drives import DifferentialDrive
from .motion import Unicycle, velocity_increment, wrap_heading
from .sensors import Bearing, Position, Range, RangeBearing

__all__ = [
    "Bearing",
    "DifferentialDrive",
    "Position",
    "Range",
    "RangeBearing",
    "Unicycle",
    "velocity_increment",
    "wrap_heading",
]
