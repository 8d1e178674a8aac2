"""Evidence for graph SLAM (issue 7) on the whole benchmark graphs against GTSAM; run by hand.

    python evidence/graph_slam.py [name ...]        # benchmark graphs (default: all of NAMES)
    python evidence/graph_slam.py --recordings       # MR.CLAM 7 (robots 1-5, batch and online) and 1
    python evidence/graph_slam.py --victoria-park    # the Victoria Park recording against ekf-slam

For each graph: our initial and final chi-square (the pipeline's defaults), iterations, solve_s
(initialization and optimization), GTSAM's error of our optimum and of its own Levenberg-Marquardt optimum
(``optimize()`` with its default parameters, the first pose held by a prior, started from the file's guess,
or for an edges-only file from odometry composed along a spanning tree), their ratio (at most 1.001 is
the same optimum), and the time ratio ours / GTSAM (each timed once, in the same run). g2o files are read
by ``readG2o``, GTSAM text files by ``load2D`` (landmarks keyed l<id>).

``--recordings``: the graph-slam pipeline on MR.CLAM Dataset7 (ATE against Vicon after SE(2) alignment and
the landmark error against the surveyed map after alignment; batch and online) and Dataset1 (landmark error;
no robot truth), with the solve time, the keyframes and the online realtime factor.

``--victoria-park``: ekf-slam and graph-slam (EKF-SLAM's association as its front end) over the whole
Victoria Park recording: the GPS RMSE after SE(2) alignment, the fixes scored, the landmarks, and the times.
"""

from __future__ import annotations

import sys
import time

import gtsam
import numpy as np

from locmap.data.datasets import load_graph, load_recording, resolve
from locmap.evaluation.scoring import score_landmarks
from locmap.pipelines.ekf_slam import PIPELINE as EKF_SLAM
from locmap.pipelines.graph_problem import problem_from_graph, solve_graph
from locmap.pipelines.graph_slam import PIPELINE
from locmap.pipelines.runner import score_result

NAMES = ("m3500", "manhattan", "intel-graph", "sphere2500", "garage", "victoria-park-graph")
# non-default settings shown too: plain Levenberg-Marquardt on Victoria Park stays in the basin of the
# first-sighting landmarks (as GTSAM's does); gn-lm's Gauss-Newton steps climb out of it to a lower one; the
# default's Cauchy warm start (warm_kernel) reaches a far lower one
EXTRA = tuple(
    ("victoria-park-graph", s)
    for s in (
        {"warm_kernel": "none"},
        {"warm_kernel": "none", "method": "lm"},
        {"warm_kernel": "none", "method": "gn"},
    )
)


def gtsam_values(graph, problem, values):
    """GTSAM Values of poses (N, 3) or (N, 4, 4) and landmarks keyed as GTSAM's readers key them."""
    out = gtsam.Values()
    for k, p in zip(problem.pose_ids.tolist(), values.poses, strict=True):
        out.insert(k, gtsam.Pose2(*p) if graph.dim == 2 else gtsam.Pose3(gtsam.Rot3(p[:3, :3]), p[:3, 3]))
    for k, p in zip(problem.landmark_ids.tolist(), values.points, strict=True):
        out.insert(gtsam.symbol("l", k), gtsam.Point2(*p))
    return out


def gtsam_optimum(path, graph, problem):
    """(GTSAM's factor graph, its LM optimum's error, seconds of optimize())."""
    if path.suffix == ".g2o":
        factors, initial = gtsam.readG2o(str(path), graph.dim == 3)
    else:
        factors, initial = gtsam.load2D(str(path))
    if not graph.has_initial_guess:
        tree = problem_from_graph(graph, "tree")
        initial = gtsam_values(graph, tree, tree.values)
    key = int(problem.pose_ids[problem.fixed[0]])
    anchored = factors.clone()
    if graph.dim == 2:
        prior = gtsam.PriorFactorPose2(key, initial.atPose2(key), gtsam.noiseModel.Isotropic.Sigma(3, 1e-6))
    else:
        prior = gtsam.PriorFactorPose3(key, initial.atPose3(key), gtsam.noiseModel.Isotropic.Sigma(6, 1e-6))
    anchored.add(prior)
    optimizer = gtsam.LevenbergMarquardtOptimizer(anchored, initial, gtsam.LevenbergMarquardtParams())
    start = time.perf_counter()
    result = optimizer.optimize()
    return factors, factors.error(result), time.perf_counter() - start, optimizer.iterations()


def main(runs) -> None:
    print(
        f"{'graph':<30} {'chi2_0':>11} {'chi2':>11} {'it':>3} {'solve_s':>7} {'gtsam(ours)':>12}"
        f" {'gtsam_opt':>12} {'ratio':>8} {'it_g':>4} {'gtsam_s':>7} {'time':>5}"
    )
    for name, settings in runs:
        path = resolve(name)
        graph = load_graph(path)
        problem, sol, solve_s = solve_graph(graph, PIPELINE.resolve(settings))
        factors, theirs, gtsam_s, gtsam_it = gtsam_optimum(path, graph, problem)
        ours = factors.error(gtsam_values(graph, problem, sol.values))
        label = " ".join([name, *(f"{k}={v}" for k, v in settings.items())])
        print(
            f"{label:<30} {sol.initial_cost:11.5g} {sol.cost:11.7g} {sol.iterations:3d} {solve_s:7.3f}"
            f" {ours:12.7g} {theirs:12.7g} {ours / theirs:8.5f} {gtsam_it:4d} {gtsam_s:7.3f}"
            f" {solve_s / gtsam_s:5.2f}"
        )


def recordings() -> None:
    print(
        f"{'dataset':<8} {'robot':>5} {'mode':<6} {'keyframes':>9} {'ate_al_m':>8} {'lm_rmse_m':>9}"
        f" {'solve_s':>7} {'online_s':>8} {'rt_online':>9}"
    )
    runs = [("mrclam7", r, m) for r in range(1, 6) for m in ("batch", "online")]
    runs += [("mrclam1", r, "batch") for r in range(1, 6)]
    for dataset, robot, mode in runs:
        rec = load_recording(dataset, robot=robot)
        res = PIPELINE.run(
            rec, PIPELINE.resolve({"mode": mode}), np.random.default_rng(0), lambda it, **_: it
        )
        m = res.extra_metrics
        scores = score_result(res, rec.groundtruth)
        ate = scores.metrics["ate_rmse_m"] if scores is not None else float("nan")
        lm = score_landmarks(res.landmarks, rec.landmarks).get("landmark_rmse_m", float("nan"))
        print(
            f"{dataset:<8} {robot:>5} {mode:<6} {res.counters['keyframes']:>9} {ate:8.3f}"
            f" {lm:9.3f} {m['solve_s']:7.3f} {m.get('online_s', float('nan')):8.2f}"
            f" {m.get('online_realtime_factor', float('nan')):9.1f}"
        )


def victoria_park() -> None:
    rec = load_recording("victoria-park")
    print(f"{'pipeline':<10} {'gnss_rmse_m':>11} {'fixes':>6} {'landmarks':>9} {'wall_s':>7} {'solve_s':>7}")
    for pipeline in (EKF_SLAM, PIPELINE):
        start = time.perf_counter()
        res = pipeline.run(rec, pipeline.resolve({}), np.random.default_rng(0), lambda it, **_: it)
        wall, m, c = time.perf_counter() - start, res.extra_metrics, res.counters
        marks, solve_s = c.get("landmarks_confirmed", c["landmarks"]), m.get("solve_s", float("nan"))
        print(
            f"{pipeline.name:<10} {m['gnss_rmse_m']:11.3f} {m['gnss_fixes_scored']:6d}"
            f" {marks:9d} {wall:7.1f} {solve_s:7.3f}"
        )


if __name__ == "__main__":
    if sys.argv[1:] == ["--recordings"]:
        recordings()
    elif sys.argv[1:] == ["--victoria-park"]:
        victoria_park()
    else:
        main([(n, {}) for n in sys.argv[1:]] or [(n, {}) for n in NAMES] + list(EXTRA))
