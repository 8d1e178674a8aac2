"""The overlay figure of a registration: the target with the source before and after, in two views."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

__all__ = ["overlay_figure"]


def overlay_figure(source: np.ndarray, target: np.ndarray, T_target_source: np.ndarray) -> Figure:
    """Target (grey), the source as given (red) and moved by ``T_target_source`` (blue), in the x-y and x-z
    planes of the target frame [m]."""
    T = np.asarray(T_target_source, dtype=float)
    moved = source @ T[:3, :3].T + T[:3, 3]
    fig = Figure(figsize=(10, 4.5))
    for ax, (a, b) in zip(fig.subplots(1, 2), ((0, 1), (0, 2)), strict=True):
        ax.scatter(target[:, a], target[:, b], s=1, c="0.6", label="target")
        ax.scatter(source[:, a], source[:, b], s=1, c="tab:red", alpha=0.5, label="source")
        ax.scatter(moved[:, a], moved[:, b], s=1, c="tab:blue", label="source registered")
        ax.set_xlabel("xyz"[a] + " [m]")
        ax.set_ylabel("xyz"[b] + " [m]")
        ax.set_aspect("equal", adjustable="datalim")
    fig.axes[0].legend(markerscale=6, loc="best")
    return fig
