"""The optional compiled backend: small_gicp (Koide, JOSS 2024), behind ``icp(..., backend="small_gicp")``.

It is the same registration in C++ (k-d tree, normals and covariances from 10 neighbours, Gauss-Newton on
ICP, point-to-plane or GICP factors with a distance rejector). Install it with ``pip install
locmap[small_gicp]``; locmap does not need it.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError

__all__ = ["align_small_gicp"]

_TYPES = {"p2p": "ICP", "p2plane": "PLANE_ICP", "gicp": "GICP"}


def align_small_gicp(src, tgt, T0, method, max_distance, max_iter, tol_translation, tol_rotation, k):
    """small_gicp's T_target_source ``(4, 4)``, its iteration count and whether it converged.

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
    return np.array(result.T_target_source), int(result.iterations), bool(result.converged)
