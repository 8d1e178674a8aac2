"""The ``graph-slam`` pipeline: optimize a pose(-landmark) graph read from a g2o, TORO or GTSAM text file, or
built from a recording's odometry and landmark readings (``graph_slam_recording``: MR.CLAM).

The default solver ``gn-lm`` takes Gauss-Newton steps first and polishes with Levenberg-Marquardt from the
cheapest iterate (``locmap.slam.graph.solver.optimize``): on Victoria Park, LM alone (ours as GTSAM's) settles
in the basin of the first-sighting landmarks at twice GTSAM's LM error, Gauss-Newton climbs out of it to a
third of that error; on the pose graphs both give the same optimum. Graphs with bearing-range landmarks
are first solved with a Cauchy kernel (``warm_kernel``) and then without: the first-sighting landmarks of a
drifted odometry contradict half of the later sightings by more than a radian, and the redescending kernel
keeps them from bending the trajectory into a wrong basin; on Victoria Park that ends at a chi-square of
4678, against 68385 without it and 210660 for GTSAM's LM.

A graph has no time axis: the Result's ``t`` is the vertex index (as float), ``mean`` the optimized poses
(``[x, y, theta]`` in 2-D, ``[x, y, z, qw, qx, qy, qz]`` in 3-D) in the order of increasing vertex id, and
``cov`` NaN (``locmap.slam.graph.solver.marginals`` gives chosen poses' covariances; all of them would cost
more than the solve). The run writes ``optimized.g2o``: the optimized vertices under their original ids and
the original edges (bearing-range sightings, which g2o cannot hold, become EDGE_SE2_XY edges with their
information mapped through the polar-to-Cartesian Jacobian), and for a graph with landmarks
``landmarks.csv`` (id, x, y [m] and the marginal covariance var_x, cov_xy, var_y [m^2] of each landmark,
from one factorization at the optimum; its time ``marginals_s`` is not part of ``solve_s``).

The runner takes a Recording: ``graph_recording(name_or_path)`` wraps the graph's path in an empty one
(metadata ``graph``), which ``run`` reads back.
"""

from __future__ import annotations

import time

import numpy as np

from ..data.datasets import resolve
from ..data.formats.g2o import format_g2o
from ..data.formats.posegraph import read_graph
from ..data.recording import LandmarkMap, Recording
from ..errors import SettingsError
from ..geometry import se3
from ..slam.graph.kernels import KERNELS
from ..slam.graph.solver import marginals
from .base import Pipeline, Result, Setting
from .defaults import SLAM, SLAM_SENSOR, named
from .graph_problem import INITS, optimized_graph, settings_kernel, solve_graph, solver_status
from .graph_slam_recording import run as run_recording
from .kinds import NON_NEGATIVE, POSITIVE, Choice, Integer

__all__ = ["PIPELINE", "graph_recording", "run"]


def graph_recording(name_or_path, data_dir=None) -> Recording:
    """An empty Recording that names a pose-graph file (metadata ``graph``), for ``runner.run``."""
    path = resolve(name_or_path, data_dir)
    return Recording(path.name, {}, metadata={"graph": str(path)})


def run(rec: Recording, settings: dict, rng: np.random.Generator, progress) -> Result:
    """Optimize the graph named by ``rec.metadata["graph"]`` (see ``graph_recording``), or for a recording
    with streams the graph of its odometry and landmark readings (``graph_slam_recording``)."""
    if "graph" not in rec.metadata:
        if not rec.streams:
            raise SettingsError(
                f"recording {rec.name!r} has no streams and names no pose-graph file (g2o, TORO, GTSAM text)"
            )
        return run_recording(rec, settings, rng, progress)
    graph = read_graph(rec.metadata["graph"], information=settings["information"])
    problem, solution, solve_s = solve_graph(graph, settings)
    values = solution.values
    if graph.dim == 2:
        mean, labels, kind = values.poses, ("x", "y", "theta"), "pose2"
    else:
        xyz, q = se3.to_xyz_quat(values.poses)
        mean, labels, kind = np.column_stack([xyz, q]), ("x", "y", "z", "qw", "qx", "qy", "qz"), "pose3"
    d = 3 if graph.dim == 2 else 6
    files = {"optimized.g2o": format_g2o(optimized_graph(graph, problem, values)).encode("ascii")}
    extra = {"solve_s": solve_s, "information_edges_changed": graph.information_changed}
    landmarks = None
    if len(problem.landmark_ids):
        start = time.perf_counter()
        cov = marginals(
            problem.factors,
            values,
            points=range(len(problem.landmark_ids)),
            fixed=problem.fixed,
            kernel=settings_kernel(settings),
        ).points
        extra["marginals_s"] = time.perf_counter() - start
        landmarks = LandmarkMap(problem.landmark_ids, values.points, cov)
    return Result(
        t=np.arange(len(mean), dtype=float),
        mean=mean,
        cov=np.full((len(mean), d, d), np.nan),
        state_labels=labels,
        kind=kind,
        frame="graph",
        landmarks=landmarks,
        solver=solver_status(solution, int(settings["max_iterations"])),
        counters={
            "poses": len(problem.pose_ids),
            "landmarks": len(problem.landmark_ids),
            "edges": len(graph.edge_ids),
            "landmark_edges": len(graph.landmark_edge_ids),
        },
        files=files,
        extra_metrics=extra,
    )


PIPELINE = Pipeline(
    "graph-slam",
    "Pose(-landmark) graph SLAM of a g2o/TORO/GTSAM file or a recording: sparse Gauss-Newton / LM",
    settings=(
        Setting(
            "init", "auto", "", "initial guess: auto (LAGO 2-D, chordal 3-D), file, tree", Choice(*INITS)
        ),
        Setting(
            "method",
            "gn-lm",
            "",
            "gn-lm (Gauss-Newton steps, then Levenberg-Marquardt from the best), lm, gn (Gauss-Newton)",
            Choice("gn-lm", "lm", "gn"),
        ),
        Setting(
            "kernel",
            None,
            "",
            "robust kernel: none, huber, cauchy (null: none for files, huber else)",
            Choice("none", *KERNELS),
        ),
        Setting(
            "kernel_scale",
            None,
            "",
            "kernel threshold on sqrt(e^T Omega e) (null: 1 files, 3 else)",
            POSITIVE,
        ),
        Setting(
            "warm_kernel",
            None,
            "",
            "solve first with this kernel, then without (null: cauchy for bearing-range graphs, else none)",
            Choice("none", *KERNELS),
        ),
        Setting("warm_scale", 3.0, "", "the warm-start kernel's threshold on sqrt(e^T Omega e)", POSITIVE),
        Setting("max_iterations", 100, "", "most linearizations", Integer(ge=1)),
        Setting(
            "mode",
            "batch",
            "",
            "recordings: batch (one solve at the end) or online (sliding windows)",
            Choice("batch", "online"),
        ),
        Setting("window", 30, "", "recordings, online: keyframes relinearized per update", Integer(ge=1)),
        Setting("solve_every", 1.0, "s", "recordings, online: data time between window updates", POSITIVE),
        Setting("keyframe_dt", 1.0, "s", "recordings: a keyframe at least this often while moving", POSITIVE),
        *named(SLAM, *SLAM_SENSOR),
        Setting(
            "rel_tol",
            1e-5,
            "",
            "stop when the chi-square falls by less than this fraction (GTSAM's default)",
            NON_NEGATIVE,
        ),
        Setting(
            "information",
            "check",
            "",
            "files: check (refuse information matrices that are not PSD) or nearest-psd (clip their negative "
            "eigenvalues; metrics count them in information_edges_changed)",
            Choice("check", "nearest-psd"),
        ),
    ),
    run=run,
)
