"""The ``laser-slam`` pipeline: laser graph SLAM, scans in, a globally consistent trajectory and map out.

One pose per scan (``slam.laser_slam.LaserGraph``). Odometry edges come from scan-to-map laser odometry
(``laser_odometry.register_scans``, started from the raw odometry increments: the poses a log carries never
reach the estimate) with their ICP covariances; loop edges from place recognition (``place_recognition.Front``
: Scan Context candidates and the scans the current estimate puts within ``search_radius``, verified by ICP),
every ``loop_every`` scans. The graph is optimized as the run goes, after each scan that closed a loop, by
``incremental_iterations`` Levenberg-Marquardt steps from the current poses, and in batch at the end; every
solve uses the robust ``kernel`` on all edges, so that a false loop, whose chi-square is large, pulls with a
weight of about k^2 / s (Cauchy).

``false_loops`` > 0 injects, before the batch solve and seeded by the run's generator, that fraction of the
loop count as false loops (``slam.laser_slam.false_loops``): pairs of scans more than 10 m apart in the
estimate, each carrying the measurement and covariance of a randomly chosen verified loop.

The Result is in the frame of the first scan (``slam``, scored after an SE(2) alignment), covariances NaN;
the map is the occupancy grid of the scans at their optimized poses (``laser_maps.build_grid``, the
``defaults.GRID_MAP`` settings with laser odometry's ranges; map.pgm + map.yaml + map.png, scored for
agreement and coverage), ``map.ply`` the same scans as points (voxel ``map_voxel``); ``optimized.g2o`` holds
the optimized poses (vertex id = scan index) and every edge, ``loops.csv`` the verified loops; the loop
pairs go to the scorer for their precision and recall.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..data.formats.g2o import format_g2o
from ..data.formats.graph import PoseGraph
from ..data.recording import Recording
from ..geometry import se2
from ..registration import voxel_downsample
from ..slam.graph.kernels import Kernel
from ..slam.laser_slam import LaserGraph, false_loops, icp_to_pose_covariance
from . import laser_odometry
from .base import Pipeline, Result, Setting
from .defaults import GRID_MAP, PLACE_RECOGNITION, without
from .kinds import NON_NEGATIVE, POSITIVE, Choice, Integer, Vector
from .laser_maps import build_grid, map_section, scan_arrays
from .place_recognition import Front, loops_csv


def run(rec: Recording, settings: dict, rng: np.random.Generator, progress) -> Result:
    """Laser graph SLAM over ``rec``'s scans (see the module docstring)."""
    front = Front(rec, settings, progress)
    kernel = (
        None if settings["kernel"] == "none" else Kernel(settings["kernel"], float(settings["kernel_scale"]))
    )
    graph, loops, solves = _incremental(front, settings, kernel)
    injected = _inject(graph, loops, settings, rng)
    solution = graph.solve(kernel, int(settings["max_iterations"]))
    poses = np.array(graph.poses)
    true_pairs = np.array([(lp.i, lp.j) for lp in loops], dtype=np.int64).reshape(-1, 2)
    _, ranges, angles = scan_arrays(rec)
    grid = build_grid(poses, ranges, angles, settings)
    text = f"{len(poses)} scans at their optimized poses, {len(loops)} verified loops"
    return Result(
        front.t,
        poses,
        np.full((len(poses), 3, 3), np.nan),
        frame="slam",
        alignment="se2",
        scoring={"loops": true_pairs.tolist(), "map_max_range_m": float(settings["max_range"])},
        grid=grid,
        sections=[map_section("Laser SLAM map", grid, {"optimized": poses[:, :2]}, text)],
        solver={
            "final_cost": solution.cost,
            "iterations": solution.iterations,
            "converged": solution.converged,
        },
        counters={
            "scans": len(poses),
            "verified": front.verified,
            "loops": len(loops),
            "false_loops_injected": injected,
            "incremental_solves": solves,
            **front.counts,
        },
        point_clouds={"map": _map(front, poses, float(settings["map_voxel"]))},
        files={"optimized.g2o": _g2o(graph).encode(), "loops.csv": loops_csv(loops)},
    )


def _incremental(front: Front, settings: dict, kernel):
    """The graph built scan by scan, loops detected against the current estimate and solved as they come:
    (graph, loops, number of incremental solves)."""
    graph = LaserGraph(floor=settings["edge_floor"])
    loops, solves = [], 0
    every, iterations = int(settings["loop_every"]), int(settings["incremental_iterations"])
    for k in range(len(front.t)):
        if k:
            z = se2.relative(front.odometry[k - 1], front.odometry[k])
            graph.add_odometry(z, front.step_covs[k])
        if k % every:
            continue
        new = front.detect(k, np.array(graph.poses))
        for lp in new:
            graph.add_loop(lp.j, lp.i, lp.match.z, icp_to_pose_covariance(lp.match.z, lp.match.cov))
        loops += new
        if new and iterations:
            graph.solve(kernel, iterations)
            solves += 1
    return graph, loops, solves


def _inject(graph: LaserGraph, loops: list, settings: dict, rng: np.random.Generator) -> int:
    """Add the seeded false loops (module docstring); returns how many."""
    if not loops or settings["false_loops"] <= 0:
        return 0
    pairs, source = false_loops(
        [(lp.j, lp.i) for lp in loops], np.array(graph.poses)[:, :2], rng, float(settings["false_loops"])
    )
    for (j, i), s in zip(pairs.tolist(), source.tolist(), strict=True):
        match = loops[s].match
        graph.add_loop(j, i, match.z, icp_to_pose_covariance(match.z, match.cov))
    return len(pairs)


def _map(front: Front, poses: np.ndarray, voxel: float) -> np.ndarray:
    """Every scan at its optimized pose, voxel-downsampled, as (M, 3) points with z = 0."""
    world = [c @ se2.to_matrix(p)[:2, :2].T + p[:2] for c, p in zip(front.clouds, poses, strict=True)]
    cloud = voxel_downsample(np.concatenate(world), voxel)
    return np.column_stack([cloud, np.zeros(len(cloud))])


def _g2o(graph: LaserGraph) -> str:
    """optimized.g2o: the optimized poses and every edge of the graph, scan index as vertex id."""
    factors = graph.factors()
    poses = np.array(graph.poses)
    return format_g2o(
        PoseGraph(
            2,
            np.arange(len(poses)),
            poses,
            np.concatenate([f.keys for f in factors]),
            np.concatenate([f.measurement for f in factors]),
            np.concatenate([f.information for f in factors]),
            fixed=np.array([0]),
        )
    )


PIPELINE = Pipeline(
    "laser-slam",
    "Laser graph SLAM: ICP odometry and verified loop edges, robust incremental and batch solves",
    settings=(
        *laser_odometry.PIPELINE.settings,
        *without(GRID_MAP, "min_range", "max_range"),
        *(replace(s, default=3.0) if s.name == "search_radius" else s for s in PLACE_RECOGNITION),
        Setting("loop_every", 1, "", "scans between loop queries", Integer(ge=1)),
        Setting(
            "kernel",
            "cauchy",
            "",
            'robust kernel on the edges: "none", "huber" or "cauchy"',
            Choice("none", "huber", "cauchy"),
        ),
        Setting("kernel_scale", 3.0, "", "the kernel's threshold on sqrt(chi-square)", POSITIVE),
        Setting(
            "edge_floor",
            [0.01, 0.01, 0.005],
            "m, m, rad",
            "standard deviations added to each edge's",
            Vector(3, ge=0.0),
        ),
        Setting("incremental_iterations", 5, "", "LM steps after each loop (0: batch only)", Integer(ge=0)),
        Setting("max_iterations", 100, "", "LM steps of the batch solve", Integer(ge=1)),
        Setting("false_loops", 0.0, "", "false loops injected, a fraction of the loops found", NON_NEGATIVE),
    ),
    run=run,
)
