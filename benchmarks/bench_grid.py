"""Occupancy grid mapping speed: cell updates per second of ``mapping.integrate_scans`` (exact traversal,
compiled) against a plain vectorized numpy ray caster, on the same scans, in the same run.

The numpy caster samples every beam of a scan at half-cell steps (one flat array over all beams' samples),
takes the cells of the samples, keeps each cell once per scan (a scatter of the flat index, 3x faster than
``np.unique``'s sort; hits taking precedence) and adds the log odds with the same clamping. Both map the
intel corrected log (910 scans of 180 beams) at its corrected poses with the same inverse sensor model; a
cell update is one cell changed by one scan. The maps they make are compared too (the fraction of cells
whose occupied / free / unknown class differs: the sampled rays miss corner cells the exact traversal
visits).

Run: ``python benchmarks/bench_grid.py [RESOLUTION] [REPEATS]`` (default 0.05 m, 3; best of the repeats).
"""

from __future__ import annotations

import sys
import time

import numpy as np

from locmap.data.datasets import load_recording
from locmap.mapping.occupancy import L_FREE, L_MAX, L_MIN, L_OCC, integrate_scans

MAX_RANGE = (
    40.0  # m: intel's returns reach 81.83 m, the SICK's no-return reading; beams beyond are "no return"
)
FREE_RANGE = 10.0  # m of free space along a no-return beam


def numpy_caster(grid, poses, ranges, angles) -> int:
    """The reference: sampled rays, each cell once per scan; updates ``grid`` (an OccupancyGrid large enough)
    in place, returns the number of cell updates."""
    res, (ny, nx), lo = grid.resolution, grid.shape, grid.origin
    flat = grid.log_odds.reshape(-1)
    slot, is_hit = np.zeros(flat.size, dtype=np.int64), np.zeros(flat.size, dtype=bool)
    updates = 0
    for pose, r in zip(poses, ranges, strict=True):
        returned = np.isfinite(r) & (r < MAX_RANGE)
        length = np.where(returned, r, FREE_RANGE)
        a = pose[2] + angles
        count = np.ceil(length / (0.5 * res)).astype(np.int64)  # samples per beam, half a cell apart
        beam = np.repeat(np.arange(len(r)), count)
        step = (np.arange(beam.size) - np.repeat(np.cumsum(count) - count, count)) * (0.5 * res)
        free = _flat(pose[0] + step * np.cos(a[beam]), pose[1] + step * np.sin(a[beam]), lo, res, nx)
        ends = _flat(pose[0] + r[returned] * np.cos(a[returned]), pose[1] + r[returned] * np.sin(a[returned]),
                     lo, res, nx)  # fmt: skip
        hits = _once(ends, slot)
        free = _once(free, slot)
        is_hit[hits] = True
        free = free[~is_hit[free]]
        is_hit[hits] = False
        flat[free] = np.maximum(flat[free] + L_FREE, L_MIN)
        flat[hits] = np.minimum(flat[hits] + L_OCC, L_MAX)
        updates += len(free) + len(hits)
    assert flat.size == ny * nx
    return updates


def _once(cells, slot):
    """``cells`` without repeats, in O(n): each writes its position into ``slot`` and keeps itself only where
    its own position survived (a scatter instead of a sort)."""
    order = np.arange(len(cells))
    slot[cells] = order
    return cells[slot[cells] == order]


def _flat(x, y, lo, res, nx):
    return np.floor((y - lo[1]) / res).astype(np.int64) * nx + np.floor((x - lo[0]) / res).astype(np.int64)


def main(resolution: float = 0.05, repeats: int = 3) -> None:
    rec = load_recording("intel-log")
    scans = rec["scans"]
    poses = np.asarray(scans["pose"], dtype=float)
    ranges = scans.ragged["ranges"].reshape(len(scans), -1)
    angles = scans["angle_min"][0] + scans["angle_increment"][0] * np.arange(ranges.shape[1])
    integrate_scans(
        None, poses[:2], ranges[:2], angles, max_range=MAX_RANGE, resolution=resolution
    )  # compile
    fast_t, ref_t = np.inf, np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        fast = integrate_scans(None, poses, ranges, angles, max_range=MAX_RANGE, free_range=FREE_RANGE,
                               resolution=resolution)  # fmt: skip
        fast_t = min(fast_t, time.perf_counter() - start)
        ref = type(fast)(np.zeros(fast.shape), fast.resolution, fast.origin)
        start = time.perf_counter()
        ref_updates = numpy_caster(ref, poses, ranges, angles)
        ref_t = min(ref_t, time.perf_counter() - start)
    fast_updates = _count(poses, ranges, angles, resolution)
    classes = [np.digitize(g.probabilities(), [0.196, 0.65]) for g in (fast, ref)]
    print(f"intel, {len(poses)} scans x {len(angles)} beams, {resolution} m cells, grid {fast.shape}")
    print(f"{'caster':28s} {'updates':>12s} {'time [s]':>9s} {'M cells/s':>10s}")
    print(
        f"{'numpy sampled (reference)':28s} {ref_updates:12d} {ref_t:9.3f} {ref_updates / ref_t / 1e6:10.1f}"
    )
    print(
        f"{'locmap exact (numba)':28s} {fast_updates:12d} {fast_t:9.3f} {fast_updates / fast_t / 1e6:10.1f}"
    )
    print(f"speed-up {fast_updates / fast_t / (ref_updates / ref_t):.1f}x in cell updates per second; "
          f"{np.mean(classes[0] != classes[1]):.2%} of cells classed differently")  # fmt: skip


def _count(poses, ranges, angles, resolution) -> int:
    """The cell updates ``integrate_scans`` makes (the compiled kernel's own count)."""
    from locmap.mapping.occupancy_raycast import cast_scans

    grid = integrate_scans(None, poses, ranges, angles, max_range=MAX_RANGE, free_range=FREE_RANGE,
                           resolution=resolution)  # fmt: skip
    zero = np.zeros(grid.shape)
    model = (MAX_RANGE, 0.0, FREE_RANGE, L_OCC, L_FREE, L_MIN, L_MAX)
    return int(cast_scans(zero, grid.origin, grid.resolution, poses, ranges, angles, *model))


if __name__ == "__main__":
    main(*(float(a) for a in sys.argv[1:2]), *(int(a) for a in sys.argv[2:3]))
