"""Grid (histogram) localization: the discrete Bayes filter of ``locmap.estimation.histogram`` over poses.

The belief is a probability per cell of a regular (x, y, theta) grid, theta periodic. A motion [ds, dtheta]
[m, rad] moves each heading slice theta_k by [ds cos theta_k, ds sin theta_k] with a Gaussian blur of the
position (the slices move differently, so the shift is done slice by slice), then shifts and blurs all
headings by dtheta. A measurement multiplies by its likelihood at the cell centres (12.15b).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from ..estimation.histogram import Grid, HistogramFilter, gaussian_kernel

__all__ = ["cell_poses", "pose_grid", "predict_motion"]


def pose_grid(extent, resolution: float, headings: int) -> Grid:
    """The (x, y, theta) grid over ``extent`` (xmin, xmax, ymin, ymax) [m] with square cells of
    ``resolution`` [m] and ``headings`` heading cells over [-pi, pi)."""
    xmin, xmax, ymin, ymax = (float(v) for v in extent)
    if not (xmin < xmax and ymin < ymax):
        raise InputError(f"extent must be (xmin, xmax, ymin, ymax) with min < max, got {extent!r}")
    if not resolution > 0 or int(headings) != headings or headings < 1:
        raise InputError(
            f"resolution must be positive and headings a positive integer, got {resolution}, {headings}"
        )
    shape = (math.ceil((xmax - xmin) / resolution), math.ceil((ymax - ymin) / resolution), int(headings))
    return Grid(
        np.array([xmin, ymin, -math.pi]),
        np.array([resolution, resolution, 2.0 * math.pi / headings]),
        shape,
        (False, False, True),
    )


def predict_motion(
    hf: HistogramFilter, ds: float, dtheta: float, std_xy: float, std_theta: float
) -> HistogramFilter:
    """p(x' | u) applied to the belief: each heading slice shifted by ds [cos, sin](theta_k) and blurred by
    N(0, std_xy^2) per axis, then all headings shifted by ``dtheta`` and blurred by N(0, std_theta^2)."""
    g = hf.grid
    if g.ndim != 3 or not g.periodic[2]:
        raise InputError("predict_motion needs an (x, y, theta) grid with a periodic heading axis")
    plane = Grid(g.origin[:2], g.resolution[:2], g.shape[:2], (False, False))
    kernel = gaussian_kernel(plane, [std_xy, std_xy])
    out = np.empty_like(hf.belief)
    for k, theta in enumerate(g.centers(2)):
        mass = hf.belief[:, :, k].sum()
        if mass <= 0.0:
            out[:, :, k] = 0.0
            continue
        moved = HistogramFilter(plane, hf.belief[:, :, k]).predict(
            [ds * math.cos(theta), ds * math.sin(theta)], kernel
        )
        out[:, :, k] = moved.belief * mass
    turned = HistogramFilter(g, out)
    return turned.predict([0.0, 0.0, dtheta], gaussian_kernel(g, [0.0, 0.0, std_theta]))


def cell_poses(grid: Grid) -> np.ndarray:
    """The cell centres as poses ``(N, 3)``, in the belief's C order (``belief.ravel()``)."""
    return grid.points().reshape(-1, 3)
