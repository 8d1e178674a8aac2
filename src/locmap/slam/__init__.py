"""SLAM: EKF-SLAM, FastSLAM and graph SLAM."""
