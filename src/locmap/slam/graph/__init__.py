"""Graph SLAM: factors, sparse Gauss-Newton and Levenberg-Marquardt, initialization, marginals."""
