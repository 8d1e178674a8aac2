"""Graph SLAM: factors, sparse Gauss-Newton and Levenberg-Marquardt, initialization, marginals, and a
pose-landmark graph built online with sliding-window solves."""

from ..._lazy import exports

__all__, __getattr__, __dir__ = exports(
    __name__,
    {
        "factors": (
            "BearingRange2D",
            "Between2D",
            "Between3D",
            "PointInPose2D",
            "PointInPose3D",
            "Position2D",
            "Prior2D",
            "Values",
            "batch",
            "chi2",
        ),
        "incremental": ("GraphBuilder", "solve_all", "solve_window"),
        "initialization": ("chordal", "lago", "spanning_tree"),
        "kernels": ("Kernel",),
        "solver": ("Marginals", "Solution", "marginals", "optimize", "total_cost"),
    },
)
