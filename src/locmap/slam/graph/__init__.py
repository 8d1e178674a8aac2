"""Graph SLAM: factors, sparse Gauss-Newton and Levenberg-Marquardt, initialization, marginals, and a
pose-landmark graph built online with sliding-window solves."""

from .factors import (
    BearingRange2D,
    Between2D,
    Between3D,
    PointInPose2D,
    PointInPose3D,
    Position2D,
    Prior2D,
    Values,
    batch,
    chi2,
)
from .incremental import GraphBuilder, solve_all, solve_window
from .initialization import chordal, lago, spanning_tree
from .kernels import Kernel
from .solver import Marginals, Solution, marginals, optimize, total_cost

__all__ = [
    "BearingRange2D",
    "Between2D",
    "Between3D",
    "GraphBuilder",
    "Kernel",
    "Marginals",
    "PointInPose2D",
    "PointInPose3D",
    "Position2D",
    "Prior2D",
    "Solution",
    "Values",
    "batch",
    "chi2",
    "chordal",
    "lago",
    "marginals",
    "optimize",
    "solve_all",
    "solve_window",
    "spanning_tree",
    "total_cost",
]
