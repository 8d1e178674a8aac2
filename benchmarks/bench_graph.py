"""solve_s of the graph-slam solver against GTSAM's LevenbergMarquardtOptimizer.optimize() on the same files.

Run: python benchmarks/bench_graph.py [name ...]  (registered graph names; default the four benchmarks and
Victoria Park, GTSAM reading g2o files with readG2o and text graphs with load2D).
Both stop on the same relative decrease of the cost, GTSAM's default 1e-5 and then 1e-6; each is timed best
of 3 and the ratio ours / GTSAM is printed (goal <= 1, never > 3).
"""

from __future__ import annotations

import sys
import time

import gtsam

from locmap.data.datasets import load_graph, resolve
from locmap.pipelines.graph_slam import PIPELINE, solve_graph

NAMES = ("m3500", "intel-graph", "sphere2500", "garage", "victoria-park-graph")


def gtsam_seconds(path, is3d: bool, rel_tol: float) -> float:
    if path.suffix == ".g2o":
        graph, initial = gtsam.readG2o(str(path), is3d)
    else:
        graph, initial = gtsam.load2D(str(path))
    key = int(initial.keys()[0])
    if is3d:
        prior = gtsam.PriorFactorPose3(key, initial.atPose3(key), gtsam.noiseModel.Isotropic.Sigma(6, 1e-6))
    else:
        prior = gtsam.PriorFactorPose2(key, initial.atPose2(key), gtsam.noiseModel.Isotropic.Sigma(3, 1e-6))
    graph.add(prior)
    params = gtsam.LevenbergMarquardtParams()
    params.setRelativeErrorTol(rel_tol)
    optimizer = gtsam.LevenbergMarquardtOptimizer(graph, initial, params)
    start = time.perf_counter()
    optimizer.optimize()
    return time.perf_counter() - start


def main(names) -> None:
    print(f"{'graph':<12} {'rel_tol':>7} {'ours_s':>8} {'gtsam_s':>8} {'ratio':>6}")
    for name in names:
        path = resolve(name)
        g = load_graph(path)
        for rel_tol in (1e-5, 1e-6):
            settings = PIPELINE.resolve({"rel_tol": rel_tol})
            ours = min(solve_graph(g, settings)[2] for _ in range(3))
            theirs = min(gtsam_seconds(path, g.dim == 3, rel_tol) for _ in range(3))
            print(f"{name:<12} {rel_tol:7.0e} {ours:8.3f} {theirs:8.3f} {ours / theirs:6.2f}")


if __name__ == "__main__":
    main(sys.argv[1:] or NAMES)
