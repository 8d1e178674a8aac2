"""SLAM: EKF-SLAM, FastSLAM and graph SLAM."""

from .._lazy import exports

__all__, __getattr__, __dir__ = exports(
    __name__,
    {
        "ekf_slam": ("Association", "EkfSlam"),
        "fastslam": ("FastSlam", "LandmarkPool"),
    },
)
