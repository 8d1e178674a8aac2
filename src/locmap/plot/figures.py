"""Figures for reports. Each function returns a matplotlib Figure (no pyplot state, no display).

matplotlib is imported when the first figure is drawn, so importing this module (as the run folder writer
does, with or without a report) costs nothing.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure
    from matplotlib.patches import Ellipse

__all__ = ["consistency", "errors_with_bounds", "outage_error", "trajectory"]


def trajectory(
    estimates: dict[str, np.ndarray],
    truth: np.ndarray | None = None,
    covs: np.ndarray | None = None,
    landmarks: np.ndarray | None = None,
    ellipses: int = 25,
    sigma: float = 3.0,
    title: str = "Trajectory",
) -> Figure:
    """Planar paths ``(N, >=2)`` by label, the truth dashed, ``sigma`` ellipses of the first estimate.

    ``covs`` is ``(N, >=2, >=2)`` for the first estimate; ``ellipses`` of them are drawn, evenly spaced.
    """
    fig = _figure((7.5, 6.5))
    ax = fig.add_subplot()
    if landmarks is not None and len(landmarks):
        ax.plot(landmarks[:, 0], landmarks[:, 1], "k^", ms=6, label="landmarks")
    if truth is not None:
        ax.plot(truth[:, 0], truth[:, 1], "k--", lw=1.2, label="ground truth")
    for i, (label, xy) in enumerate(estimates.items()):
        ax.plot(xy[:, 0], xy[:, 1], lw=1.2, label=label, color=f"C{i}")
    if covs is not None and ellipses > 0:
        first = next(iter(estimates.values()))
        for k in np.linspace(0, len(first) - 1, min(ellipses, len(first))).astype(int):
            ax.add_patch(_ellipse(first[k, :2], covs[k, :2, :2], sigma, "C0"))
    # frame the paths and the map, not the ellipses (dead reckoning's grow far beyond them)
    shown = [xy[:, :2] for xy in estimates.values()] + [a[:, :2] for a in (truth, landmarks) if a is not None]
    points = np.concatenate([p for p in shown if len(p)])
    lo, hi = points.min(axis=0), points.max(axis=0)
    pad = 0.08 * max(float(np.max(hi - lo)), 1e-3)
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def errors_with_bounds(
    t: np.ndarray, errors: np.ndarray, sigmas: np.ndarray, labels: list[str], sigma: float = 3.0
) -> Figure:
    """One panel per state component: the error against time and the +-``sigma`` standard-deviation band."""
    k = errors.shape[1]
    fig = _figure((8, 2.2 * k))
    axes = fig.subplots(k, 1, sharex=True, squeeze=False)[:, 0]
    for i, ax in enumerate(axes):
        ax.fill_between(t, -sigma * sigmas[:, i], sigma * sigmas[:, i], color="C0", alpha=0.2, lw=0)
        ax.plot(t, errors[:, i], color="C3", lw=0.8)
        ax.set_ylabel(labels[i])
        ax.grid(alpha=0.3)
    axes[0].set_title(f"Estimation error with {sigma:g}-sigma bounds")
    axes[-1].set_xlabel("time [s]")
    return fig


def outage_error(t: np.ndarray, error_xy: np.ndarray, sigma_xy: np.ndarray, window, margin: float = 20.0):
    """The horizontal error |e_xy| (K, 2) against time through an aiding outage ``window`` (t0, t1) [s]
    (shaded, with ``margin`` seconds either side), with the 3-sigma radius 3 sqrt(sx^2 + sy^2) where known."""
    a, b = window
    near = (t >= a - margin) & (t <= b + margin)
    fig = _figure((8, 3))
    ax = fig.add_subplot()
    ax.axvspan(a, b, color="0.85", zorder=0, label="outage")
    ax.plot(t[near], np.hypot(*error_xy[near].T), color="C3", lw=1.0, label="horizontal error")
    ax.plot(t[near], 3.0 * np.hypot(*sigma_xy[near].T), color="C0", lw=0.8, ls="--", label="3-sigma radius")
    ax.set_title(f"Horizontal error through the outage {a:.0f}-{b:.0f} s")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("error [m]")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    return fig


def consistency(
    t: np.ndarray, values: np.ndarray, lower: float, upper: float, name: str, dof: int, mean_of: int = 1
) -> Figure:
    """A NEES or NIS series against its chi-square band [lower, upper] (``mean_of`` runs averaged)."""
    fig = _figure((8, 3))
    ax = fig.add_subplot()
    ax.axhspan(lower, upper, color="C2", alpha=0.2, lw=0, label="95% chi-square band")
    ax.plot(t, values, ".", ms=2, color="C0", label=name)
    ax.axhline(dof, color="k", lw=0.8, ls=":", label=f"expected ({dof})")
    runs = f" averaged over {mean_of} runs" if mean_of > 1 else ""
    ax.set_title(f"{name}{runs}: mean {np.nanmean(values):.2f}")
    ax.set_xlabel("time [s]")
    ax.set_yscale("log")
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def _figure(figsize: tuple[float, float]) -> Figure:
    from matplotlib.figure import Figure

    return Figure(figsize=figsize)


def _ellipse(center, cov, sigma, color) -> Ellipse:
    from matplotlib.patches import Ellipse

    vals, vecs = np.linalg.eigh(cov)
    vals = np.clip(vals, 0.0, None)
    angle = np.degrees(np.arctan2(vecs[1, 1], vecs[0, 1]))
    w, h = 2.0 * sigma * np.sqrt(vals[::-1])
    return Ellipse(center, w, h, angle=angle, fill=False, color=color, lw=0.7, alpha=0.45, ls="--")
