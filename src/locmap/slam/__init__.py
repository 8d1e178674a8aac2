"""SLAM: EKF-SLAM, FastSLAM and graph SLAM."""

from .ekf_slam import Association, EkfSlam
from .fastslam import FastSlam, LandmarkPool

__all__ = ["Association", "EkfSlam", "FastSlam", "LandmarkPool"]
