"""solve_s of the graph-slam solver against GTSAM's LevenbergMarquardtOptimizer.optimize() on the same files.

Run: python benchmarks/bench_graph.py [name ...]  (registered graph names; default the four benchmarks).
Each is timed best of 3; the ratio ours / GTSAM is printed (goal <= 1, never > 3).
"""

from __future__ import annotations

import sys
import time

import gtsam

from locmap.data.datasets import load_graph, resolve
from locmap.pipelines.graph_slam import PIPELINE, solve_graph

NAMES = ("m3500", "intel-graph", "sphere2500", "garage")


def gtsam_seconds(path, is3d: bool) -> float:
    graph, initial = gtsam.readG2o(str(path), is3d)
    key = int(initial.keys()[0])
    if is3d:
        prior = gtsam.PriorFactorPose3(key, initial.atPose3(key), gtsam.noiseModel.Isotropic.Sigma(6, 1e-6))
    else:
        prior = gtsam.PriorFactorPose2(key, initial.atPose2(key), gtsam.noiseModel.Isotropic.Sigma(3, 1e-6))
    graph.add(prior)
    optimizer = gtsam.LevenbergMarquardtOptimizer(graph, initial, gtsam.LevenbergMarquardtParams())
    start = time.perf_counter()
    optimizer.optimize()
    return time.perf_counter() - start


def main(names) -> None:
    settings = PIPELINE.resolve({})
    print(f"{'graph':<12} {'ours_s':>8} {'gtsam_s':>8} {'ratio':>6}")
    for name in names:
        path = resolve(name)
        g = load_graph(path)
        ours = min(solve_graph(g, settings)[2] for _ in range(3))
        theirs = min(gtsam_seconds(path, g.dim == 3) for _ in range(3))
        print(f"{name:<12} {ours:8.3f} {theirs:8.3f} {ours / theirs:6.2f}")


if __name__ == "__main__":
    main(sys.argv[1:] or NAMES)
