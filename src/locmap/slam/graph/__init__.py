"""Graph SLAM: factors, sparse Gauss-Newton and Levenberg-Marquardt, initialization, marginals, and a
pose-landmark graph built online with sliding-window solves."""

from ..._lazy import exports
from . import factors as _factors

__all__, __getattr__, __dir__ = exports(
    __name__,
    {
        "factors": tuple(_factors.__all__),
        "incremental": ("GraphBuilder", "solve_all", "solve_window"),
        "initialization": ("chordal", "lago", "spanning_tree"),
        "kernels": ("Kernel",),
        "solver": ("Marginals", "Solution", "marginals", "optimize", "total_cost"),
    },
)
