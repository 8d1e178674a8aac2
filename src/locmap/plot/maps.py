"""The figure of an occupancy grid map with paths drawn on it (no pyplot state; matplotlib on first use)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["grid_figure"]


def grid_figure(grid, paths=None, title: str = "") -> Figure:
    """``grid`` (an OccupancyGrid) in grey levels (black occupied, white free, grey unknown) with ``paths``
    (label -> (N, 2) x, y [m]) over it, in metres."""
    from matplotlib.figure import Figure

    ny, nx = grid.shape
    fig = Figure(figsize=(8.0, max(3.0, min(8.0, 8.0 * ny / max(nx, 1)))))
    ax = fig.subplots()
    ax.imshow(1.0 - grid.probabilities(), origin="lower", extent=grid.extent(), cmap="gray", vmin=0, vmax=1)
    colors = ("tab:blue", "tab:red", "tab:green", "tab:orange", "tab:purple")
    for (label, xy), color in zip((paths or {}).items(), colors, strict=False):
        xy = np.asarray(xy, dtype=float)
        ax.plot(xy[:, 0], xy[:, 1], lw=0.8, color=color, label=label)
    if paths:
        ax.legend(loc="best", fontsize=8)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    ax.set_aspect("equal")
    return fig
