"""solve_s of the graph-slam solver against GTSAM's LevenbergMarquardtOptimizer.optimize() on the same files.

Run: python benchmarks/bench_graph.py [name ...]  (registered graph names; default the four benchmarks and
Victoria Park, GTSAM reading g2o files with readG2o and text graphs with load2D), or
python benchmarks/bench_graph.py --online  (MR.CLAM 7 robot 1: the online window solves against ISAM2).
Both stop on the same relative decrease of the cost, GTSAM's default 1e-5 and then 1e-6; each is timed best
of 3 and the ratio ours / GTSAM is printed (goal <= 1, never > 3).
"""

from __future__ import annotations

import sys
import time

import gtsam
import numpy as np

from locmap.data.datasets import load_graph, load_recording, resolve
from locmap.pipelines.base import Result
from locmap.pipelines.defaults import SLAM_BY_STREAM
from locmap.pipelines.ekf_slam import Motion
from locmap.pipelines.graph_problem import solve_graph
from locmap.pipelines.graph_slam import PIPELINE
from locmap.pipelines.graph_slam_recording import _epochs
from locmap.pipelines.runner import score_result
from locmap.slam.graph.incremental import GraphBuilder, solve_window
from locmap.slam.graph.kernels import Kernel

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


def online_against_isam2(dataset: str = "mrclam7", robot: int = 1) -> None:
    """The online mode's window solves against GTSAM's ISAM2 fed the same factors and initial estimates at
    the same updates (every ``solve_every`` s of data), the solver calls alone timed (Huber 3 on every
    factor in both); the last estimate's aligned ATE of each as a check that both did the work."""
    rec = load_recording(dataset, robot=robot)
    s = PIPELINE.resolve({"mode": "online"})
    profile = dict(SLAM_BY_STREAM["landmarks"])
    motion = Motion(rec, profile)
    R = np.diag([profile["range_std"] ** 2, profile["bearing_std"] ** 2])
    kernel = Kernel("huber", 3.0)
    builder = GraphBuilder()
    updates, ours, last = [], 0.0, -np.inf
    for t, kind, item in _epochs(rec, motion.stream):
        if kind == "move":
            builder.move(motion.model, *motion.step(item))
            if t - builder.times[-1] < s["keyframe_dt"] if builder.times else True:
                continue
            builder.keyframe(t)
        else:
            builder.keyframe(t)
            builder.observe(*item, R)
        if t - last >= s["solve_every"]:
            f = builder.factors()
            updates.append(
                (len(f[0].keys), len(f[1].keys) if len(f) > 1 else 0, builder.values(), len(builder.poses))
            )
            start = time.perf_counter()
            solve_window(builder, int(s["window"]), method="gn-lm", kernel=kernel, rel_tol=s["rel_tol"])
            ours += time.perf_counter() - start
            last = t
    f = builder.factors()
    params = gtsam.ISAM2Params()
    params.setFactorization("QR")  # its default Cholesky reports an indeterminate system at update 113
    isam = gtsam.ISAM2(params)
    done_b, done_s, done_p, done_l, theirs = 0, 0, 0, 0, 0.0
    huber = gtsam.noiseModel.mEstimator.Huber.Create(3.0)
    for nb, ns, values, _ in updates:
        graph, new = gtsam.NonlinearFactorGraph(), gtsam.Values()
        if done_p == 0:
            graph.add(
                gtsam.PriorFactorPose2(0, gtsam.Pose2(0, 0, 0), gtsam.noiseModel.Isotropic.Sigma(3, 1e-6))
            )
        for k in range(done_b, nb):
            i, j = f[0].keys[k]
            noise = gtsam.noiseModel.Robust.Create(
                huber, gtsam.noiseModel.Gaussian.Information(f[0].information[k])
            )
            graph.add(gtsam.BetweenFactorPose2(int(i), int(j), gtsam.Pose2(*f[0].measurement[k]), noise))
        for k in range(done_s, ns):
            i, lm = f[1].keys[k]
            b, r = f[1].measurement[k]
            noise = gtsam.noiseModel.Robust.Create(
                huber, gtsam.noiseModel.Gaussian.Information(f[1].information[k])
            )
            graph.add(gtsam.BearingRangeFactor2D(int(i), gtsam.symbol("l", int(lm)), gtsam.Rot2(b), r, noise))
        for p in range(done_p, len(values.poses)):
            new.insert(p, gtsam.Pose2(*values.poses[p]))
        for lm in range(done_l, len(values.points)):
            new.insert(gtsam.symbol("l", lm), gtsam.Point2(*values.points[lm]))
        start = time.perf_counter()
        isam.update(graph, new)
        theirs += time.perf_counter() - start
        done_b, done_s, done_p, done_l = nb, ns, len(values.poses), len(values.points)
    est = isam.calculateEstimate()
    isam_poses = np.array(
        [[est.atPose2(p).x(), est.atPose2(p).y(), est.atPose2(p).theta()] for p in range(done_p)]
    )
    t_kf = np.array(builder.times)
    ate_ours = _aligned_ate(rec, t_kf, np.array(builder.poses))
    ate_isam = _aligned_ate(rec, t_kf[:done_p], isam_poses)
    span = float(t_kf[-1] - t_kf[0])
    print(
        f"\n{dataset} robot {robot}: {len(updates)} updates over {span:.0f} s; window solves {ours:.2f} s"
        f" (realtime x{span / ours:.0f}), ISAM2 updates {theirs:.2f} s (x{span / theirs:.0f}); ratio"
        f" {ours / theirs:.2f}; last estimate's aligned ATE {ate_ours:.3f} m vs ISAM2 {ate_isam:.3f} m"
    )


def _aligned_ate(rec, t, poses) -> float:
    """The position RMSE [m] of planar ``poses`` at ``t`` after their SE(2) fit to the ground truth."""
    result = Result(t, poses, np.full((len(t), 3, 3), np.nan), frame="slam", alignment="se2")
    return score_result(result, rec.groundtruth).metrics["ate_rmse_m"]


if __name__ == "__main__":
    if sys.argv[1:] == ["--online"]:
        online_against_isam2()
    else:
        main(sys.argv[1:] or NAMES)
