"""A simulated spinning 3-D LiDAR: rays cast against planes and boxes, a beam pattern, range noise, motion.

The scene is infinite planes (a point and a normal) and axis-aligned boxes (corners ``lo``, ``hi``), in the
world frame [m]. A ray o + r d (|d| = 1) meets a plane n . (x - p) = 0 at r = n . (p - o) / (n . d), and a
box by the slab method: r_near = max over axes of min(r_lo, r_hi), r_far = min of the max, a hit when
r_far >= max(r_near, 0), at r_near, or at r_far from inside the box (a room is a box seen from within). The
range is the nearest hit; a ray without a hit within ``max_range`` gives no point.

``BeamPattern``: ``rings`` beams at elevations spread evenly over ``elevation_deg`` (e.g. -25..15 deg),
each fired at ``columns`` azimuths over a full turn; 64 x 1100 beams give about 70 000 points indoors.
Range noise is Gaussian, ``range_std`` [m] along the beam. Motion: during one sweep the sensor moves from
``T_start`` to ``T_end`` at constant velocity, T(s) = T_start Exp(s Log(T_start^-1 T_end)) with s the
column's fraction of the turn, and each column is cast from its own pose; ``lidar_scan`` then expresses
every point in the frame at the end of the sweep, as a driver stamps a scan (the motion distortion that
deskewing undoes). Without ``T_end`` the sensor stands still.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import as_matrix, as_vector
from ..errors import InputError
from ..geometry import se3

__all__ = ["BeamPattern", "Box", "Plane", "cast", "lidar_scan", "room_scene"]


@dataclass(frozen=True)
class Plane:
    """The plane through ``point`` (3,) with normal ``normal`` (3,) [m]."""

    point: tuple[float, float, float]
    normal: tuple[float, float, float]


@dataclass(frozen=True)
class Box:
    """The axis-aligned box between corners ``lo`` and ``hi`` (3,) [m]."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]


@dataclass(frozen=True)
class BeamPattern:
    """``rings`` elevations evenly over ``elevation_deg`` (lowest, highest), ``columns`` azimuths a turn."""

    rings: int = 64
    columns: int = 1100
    elevation_deg: tuple[float, float] = (-25.0, 15.0)
    max_range: float = 100.0

    def directions(self) -> np.ndarray:
        """Unit beam directions ``(columns, rings, 3)`` in the sensor frame (x forward, z up), column-major
        in firing order (azimuth from 0 counterclockwise)."""
        if int(self.rings) < 1 or int(self.columns) < 1 or not float(self.max_range) > 0:
            raise InputError(f"need rings, columns >= 1 and max_range > 0, got {self}")
        lo, hi = np.radians(self.elevation_deg)
        el = np.linspace(lo, hi, int(self.rings)) if self.rings > 1 else np.array([0.5 * (lo + hi)])
        az = 2.0 * np.pi * np.arange(int(self.columns)) / int(self.columns)
        A, E = np.meshgrid(az, el, indexing="ij")
        return np.stack([np.cos(E) * np.cos(A), np.cos(E) * np.sin(A), np.sin(E)], axis=-1)


def room_scene(size=(30.0, 20.0, 4.0), pillars: int = 8, seed: int = 0) -> tuple[list[Plane], list[Box]]:
    """A hall of ``size`` [m] (a box seen from inside, floor at z = 0) with ``pillars`` random boxes and a
    sloped ramp plane, so that no direction is unconstrained."""
    rng = np.random.default_rng(seed)
    sx, sy, sz = size
    boxes = [Box((-sx / 2, -sy / 2, 0.0), (sx / 2, sy / 2, sz))]
    for _ in range(int(pillars)):
        c = rng.uniform([-sx / 2 + 2, -sy / 2 + 2], [sx / 2 - 2, sy / 2 - 2])
        half = rng.uniform(0.3, 1.2, 2)
        h = rng.uniform(0.8, sz)
        boxes.append(Box((c[0] - half[0], c[1] - half[1], 0.0), (c[0] + half[0], c[1] + half[1], h)))
    ramp = Plane(
        (sx / 2 - 1.0, 0.0, 0.0), tuple(np.array([-0.5, 0.2, 1.0]) / np.linalg.norm([-0.5, 0.2, 1.0]))
    )
    return [ramp], boxes


def cast(origins, directions, planes, boxes, max_range: float = np.inf) -> np.ndarray:
    """Ranges ``(R,)`` [m] of rays from ``origins`` ``(R, 3)`` along unit ``directions`` ``(R, 3)`` to the
    nearest plane or box surface (see the module docstring); inf where none is within ``max_range``."""
    o, d = np.asarray(origins, dtype=float), np.asarray(directions, dtype=float)
    best = np.full(len(d), np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        for plane in planes:
            n = as_vector(plane.normal, "normal", 3)
            r = ((np.asarray(plane.point) - o) @ n) / (d @ n)
            best = np.where((r > 0) & (r < best), r, best)
        for box in boxes:
            r_lo = (np.asarray(box.lo) - o) / d
            r_hi = (np.asarray(box.hi) - o) / d
            near = np.nanmax(np.minimum(r_lo, r_hi), axis=1)
            far = np.nanmin(np.maximum(r_lo, r_hi), axis=1)
            hit = far >= np.maximum(near, 0.0)
            r = np.where(near > 0, near, far)
            best = np.where(hit & (r > 0) & (r < best), r, best)
    return np.where(best <= max_range, best, np.inf)


def lidar_scan(planes, boxes, T_start, pattern: BeamPattern = BeamPattern(), *, T_end=None,
               range_std: float = 0.0, rng: np.random.Generator | None = None) -> np.ndarray:  # fmt: skip
    """One sweep's points ``(M, 3)`` [m] in the sensor frame at the end of the sweep (``T_end``, else
    ``T_start``; 4x4 world-from-sensor poses); see the module docstring."""
    T0 = as_matrix(T_start, "T_start", (4, 4))
    T1 = T0 if T_end is None else as_matrix(T_end, "T_end", (4, 4))
    if range_std < 0:
        raise InputError(f"range_std must be >= 0, got {range_std}")
    dirs = pattern.directions()  # (C, E, 3)
    cols, rings = dirs.shape[:2]
    s = np.arange(cols) / cols
    poses = T0 @ se3.exp(s[:, None] * se3.log(se3.relative(T0, T1)))  # (C, 4, 4): each column's pose
    world_dirs = np.einsum("cij,cej->cei", poses[:, :3, :3], dirs).reshape(-1, 3)
    origins = np.repeat(poses[:, :3, 3], rings, axis=0)
    r = cast(origins, world_dirs, planes, boxes, pattern.max_range)
    if range_std > 0:
        r = r + (rng or np.random.default_rng()).normal(0.0, range_std, r.shape)
    keep = np.isfinite(r) & (r > 0)
    world = origins[keep] + r[keep, None] * world_dirs[keep]
    return se3.transform_points(se3.inverse(T1), world)
