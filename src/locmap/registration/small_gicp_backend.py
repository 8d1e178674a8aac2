"""The optional compiled backend: small_gicp (Koide, JOSS 2024), behind ``icp(..., backend="small_gicp")``.

It is the same registration in C++ (k-d tree, normals and covariances from ``k`` neighbours, Gauss-Newton on
ICP, point-to-plane or GICP factors with a distance rejector). Install it with ``pip install
locmap[small_gicp]``; locmap does not need it.

Everything the result reports comes from small_gicp, so no numpy k-d tree or covariance is built:

- the covariance is sigma^2 H^-1 (``icp`` module docstring) from small_gicp's own Gauss-Newton Hessian H_R
  and cost e = sum 0.5 r^T A r at the solution. small_gicp perturbs on the right, T Exp(xi) with xi =
  [rx, ry, rz, x, y, z]; with xi reordered to translation first, Exp(delta) T = T Exp(xi) gives delta =
  Ad_T xi, Ad_T = [[R, [t]x R], [0, R]], so cov_delta = Ad_T cov_xi Ad_T^T. For ICP and GICP this equals
  the numpy path's covariance at the same T to rounding (tests); small_gicp's point-to-plane normals are
  its own, so that Hessian is of its own objective;
- the fit (``fitness``, ``inlier_rmse``) from its k-d tree's nearest neighbours of the moved source.
"""

from __future__ import annotations

import numpy as np

from ..errors import GeometryError, InputError

__all__ = ["align_small_gicp", "left_covariance"]

_TYPES = {"p2p": "ICP", "p2plane": "PLANE_ICP", "gicp": "GICP"}


def align_small_gicp(src, tgt, T0, method, max_distance, max_iter, tol_translation, tol_rotation, k):
    """small_gicp's registration of ``src`` onto ``tgt`` ``(N, 3)`` from T0: (T_target_source ``(4, 4)``,
    covariance ``(6, 6)``, iterations, converged, fitness, inlier RMSE [m], inliers); see the module
    docstring.

    Its convergence test is on the step's rotation [rad] and translation [m], as locmap's."""
    try:
        import small_gicp
    except ImportError:
        raise InputError(
            "backend 'small_gicp' needs the small_gicp package: pip install locmap[small_gicp]"
        ) from None
    source, target = small_gicp.PointCloud(src), small_gicp.PointCloud(tgt)
    tree = small_gicp.KdTree(target)
    if method != "p2p":
        small_gicp.estimate_normals_covariances(target, tree, num_neighbors=k)
        small_gicp.estimate_normals_covariances(source, num_neighbors=k)
    result = small_gicp.align(
        target,
        source,
        tree,
        init_T_target_source=np.asarray(T0, dtype=float),
        registration_type=_TYPES[method],
        max_correspondence_distance=max_distance,
        max_iterations=max_iter,
        rotation_epsilon=tol_rotation,
        translation_epsilon=tol_translation,
    )
    T = np.array(result.T_target_source)
    moved = src @ T[:3, :3].T + T[:3, 3]
    _, sq = tree.batch_nearest_neighbor_search(moved)
    sq = np.asarray(sq, dtype=float).reshape(-1)
    inside = sq[sq <= max_distance**2]
    if len(inside) < 3:
        raise GeometryError(
            f"only {len(inside)} source points lie within max_distance {max_distance} m of the target"
        )
    m = (3 if method == "p2p" else 1) * int(result.num_inliers)  # as the numpy path counts them
    cov = left_covariance(np.array(result.H), 2.0 * float(result.error), m, T)
    fit = len(inside) / len(src), float(np.sqrt(np.mean(inside))), len(inside)
    return T, cov, int(result.iterations), bool(result.converged), *fit


def left_covariance(H_right, chi2: float, m: int, T) -> np.ndarray:
    """sigma^2 H^-1 over the left perturbation [x, y, z, rx, ry, rz] of T ``(4, 4)`` from the Hessian
    ``H_right`` ``(6, 6)`` over small_gicp's right perturbation [rx, ry, rz, x, y, z], with sigma^2 =
    ``chi2`` / (``m`` - 6) for ``m`` scalar residuals (module docstring)."""
    if m <= 6:
        raise GeometryError(f"{m} residuals cannot give the covariance of 6 parameters")
    order = [3, 4, 5, 0, 1, 2]
    try:
        cov_xi = np.linalg.inv(np.asarray(H_right)[np.ix_(order, order)])
    except np.linalg.LinAlgError:
        raise GeometryError("the matched points do not constrain every degree of freedom") from None
    R, t = T[:3, :3], T[:3, 3]
    tx = np.array([[0.0, -t[2], t[1]], [t[2], 0.0, -t[0]], [-t[1], t[0], 0.0]])
    ad = np.zeros((6, 6))
    ad[:3, :3], ad[:3, 3:], ad[3:, 3:] = R, tx @ R, R
    cov = chi2 / (m - 6) * ad @ cov_xi @ ad.T
    return 0.5 * (cov + cov.T)
