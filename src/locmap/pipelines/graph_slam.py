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
``cov`` zeros (``locmap.slam.graph.solver.marginals`` gives chosen poses' covariances; all of them would cost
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
from dataclasses import dataclass

import numpy as np

from ..data.datasets import load_graph, resolve
from ..data.formats.g2o import format_g2o
from ..data.formats.posegraph import PoseGraph
from ..data.recording import LandmarkMap, Recording
from ..errors import SettingsError
from ..geometry import se3
from ..geometry.angles import wrap
from ..slam.graph import factors as fx
from ..slam.graph.initialization import chordal, lago, spanning_tree
from ..slam.graph.kernels import KERNELS, Kernel
from ..slam.graph.solver import Solution, marginals, optimize
from .base import Pipeline, Result, Setting
from .kinds import NON_NEGATIVE, POSITIVE, Choice, Integer, Vector

INITS = ("auto", "file", "tree")


@dataclass(frozen=True)
class GraphProblem:
    """A PoseGraph as factors: ``factors``, the initial ``values``, the ``fixed`` pose indices, and the file
    ids of the poses (N,) and landmarks (L,) in the order of the values' rows."""

    factors: tuple
    values: fx.Values
    fixed: np.ndarray
    pose_ids: np.ndarray
    landmark_ids: np.ndarray


def graph_recording(name_or_path, data_dir=None) -> Recording:
    """An empty Recording that names a pose-graph file (metadata ``graph``), for ``runner.run``."""
    path = resolve(name_or_path, data_dir)
    return Recording(path.name, {}, metadata={"graph": str(path)})


def problem_from_graph(graph: PoseGraph, init: str = "auto") -> GraphProblem:
    """Factors and initial values of ``graph``. ``init``: ``"auto"`` LAGO (2-D) or chordal relaxation (3-D)
    from the edges alone; ``"file"`` the file's poses (the spanning tree where it has none); ``"tree"``
    measurements composed along a spanning tree. Landmarks start at their first sighting."""
    if init not in INITS:
        raise SettingsError(f"init must be one of {INITS}, got {init!r}")
    pose_ids = np.unique(np.concatenate([graph.ids, graph.edge_ids.ravel(), graph.landmark_edge_ids[:, 0]]))
    mark_ids = np.unique(np.concatenate([graph.landmark_ids, graph.landmark_edge_ids[:, 1]]))
    n = len(pose_ids)
    edges = np.searchsorted(pose_ids, graph.edge_ids)
    fixed_ids = graph.fixed if len(graph.fixed) else pose_ids[:1]
    fixed = np.searchsorted(pose_ids, fixed_ids)
    root = int(fixed[0])
    have_file = len(graph.ids) == n and init == "file"
    if graph.dim == 2:
        z = graph.measurements
        if have_file:
            poses = graph.poses[np.argsort(graph.ids)]
        elif init == "auto":
            poses = lago(n, edges, z, graph.information, root)
        else:
            poses = spanning_tree(n, edges, z, root)
        between = fx.batch(fx.Between2D, edges, z, graph.information)
    else:
        Z = se3.from_xyz_quat(graph.measurements[:, :3], graph.measurements[:, 3:])
        if have_file:
            p = graph.poses[np.argsort(graph.ids)]
            poses = se3.from_xyz_quat(p[:, :3], p[:, 3:])
        elif init == "auto":
            poses = chordal(n, edges, Z, graph.information, root)
        else:
            poses = spanning_tree(n, edges, Z, root)
        between = fx.batch(fx.Between3D, edges, Z, graph.information)
    if not have_file:
        poses = _anchor(poses, graph, pose_ids, root)
    factors = [between]
    points = np.zeros((len(mark_ids), 2))
    if len(graph.landmark_edge_ids):
        keys = np.column_stack(
            [
                np.searchsorted(pose_ids, graph.landmark_edge_ids[:, 0]),
                np.searchsorted(mark_ids, graph.landmark_edge_ids[:, 1]),
            ]
        )
        z = graph.landmark_measurements
        cls = fx.BearingRange2D if graph.landmark_kind == "bearing_range" else fx.PointInPose2D
        factors.append(fx.batch(cls, keys, z, graph.landmark_information))
        xy = (
            np.stack([z[:, 1] * np.cos(z[:, 0]), z[:, 1] * np.sin(z[:, 0])], 1)
            if cls is fx.BearingRange2D
            else z
        )
        _, first = np.unique(keys[:, 1], return_index=True)
        p = poses[keys[first, 0]]
        c, s = np.cos(p[:, 2]), np.sin(p[:, 2])
        points[keys[first, 1]] = p[:, :2] + np.stack(
            [c * xy[first, 0] - s * xy[first, 1], s * xy[first, 0] + c * xy[first, 1]], 1
        )
        if init == "file" and len(graph.landmark_ids):
            points[np.searchsorted(mark_ids, graph.landmark_ids)] = graph.landmarks
    return GraphProblem(tuple(factors), fx.Values(poses, points), fixed, pose_ids, mark_ids)


def optimized_graph(graph: PoseGraph, problem: GraphProblem, values: fx.Values) -> PoseGraph:
    """``graph`` with every vertex and landmark at its optimized value (bearing-range edges as [dx, dy])."""
    if graph.dim == 2:
        poses = values.poses
    else:
        xyz, q = se3.to_xyz_quat(values.poses)
        poses = np.column_stack([xyz, q])
    z, info = graph.landmark_measurements, graph.landmark_information
    if graph.landmark_kind == "bearing_range" and len(z):
        b, r = z[:, 0], z[:, 1]
        c, s = np.cos(b), np.sin(b)
        J = np.stack([np.stack([-r * s, c], 1), np.stack([r * c, s], 1)], 1)  # d[dx, dy]/d[bearing, range]
        Jinv = np.linalg.inv(J)
        info = np.swapaxes(Jinv, 1, 2) @ info @ Jinv
        info = 0.5 * (info + np.swapaxes(info, 1, 2))
        z = np.stack([r * c, r * s], 1)
    return PoseGraph(
        graph.dim,
        problem.pose_ids,
        poses,
        graph.edge_ids,
        graph.measurements,
        graph.information,
        fixed=graph.fixed,
        landmark_ids=problem.landmark_ids,
        landmarks=values.points,
        landmark_edge_ids=graph.landmark_edge_ids,
        landmark_measurements=z,
        landmark_information=info,
        landmark_kind="xy",
        source="",
    )


def solve_graph(graph: PoseGraph, settings: dict) -> tuple[GraphProblem, Solution, float]:
    """Build and optimize ``graph`` with the pipeline's ``settings``: (problem, solution, solve_s), solve_s
    the time of initialization and optimization [s]."""
    kernel = _kernel(settings)
    bearing_range = graph.landmark_kind == "bearing_range" and len(graph.landmark_edge_ids) > 0
    warm = _warm_kernel(settings, "cauchy" if bearing_range else "none")
    start = time.perf_counter()
    problem = problem_from_graph(graph, settings["init"])
    solution = optimize(
        problem.factors,
        problem.values,
        fixed=problem.fixed,
        method=settings["method"],
        kernel=kernel,
        warm_kernel=warm,
        max_iterations=settings["max_iterations"],
        rel_tol=settings["rel_tol"],
    )
    return problem, solution, time.perf_counter() - start


def run(rec: Recording, settings: dict, rng: np.random.Generator, progress) -> Result:
    """Optimize the graph named by ``rec.metadata["graph"]`` (see ``graph_recording``), or for a recording
    with streams the graph of its odometry and landmark readings (``graph_slam_recording``)."""
    if "graph" not in rec.metadata:
        if not rec.streams:
            raise SettingsError(
                f"recording {rec.name!r} has no streams and names no pose-graph file (g2o, TORO, GTSAM text)"
            )
        from .graph_slam_recording import run as run_recording

        return run_recording(rec, settings, rng, progress)
    graph = load_graph(rec.metadata["graph"])
    problem, solution, solve_s = solve_graph(graph, settings)
    values = solution.values
    if graph.dim == 2:
        mean, labels, kind = values.poses, ("x", "y", "theta"), "pose2"
    else:
        xyz, q = se3.to_xyz_quat(values.poses)
        mean, labels, kind = np.column_stack([xyz, q]), ("x", "y", "z", "qw", "qx", "qy", "qz"), "pose3"
    d = 3 if graph.dim == 2 else 6
    files = {"optimized.g2o": format_g2o(optimized_graph(graph, problem, values)).encode("ascii")}
    extra, landmarks = {"solve_s": solve_s}, None
    if len(problem.landmark_ids):
        start = time.perf_counter()
        cov = marginals(
            problem.factors,
            values,
            points=range(len(problem.landmark_ids)),
            fixed=problem.fixed,
            kernel=_kernel(settings),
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


def solver_status(solution: Solution, max_iterations: int) -> dict:
    """A solve's status for metrics.json: costs, iterations, whether it converged or stopped at its limit."""
    return {
        "initial_cost": solution.initial_cost,
        "final_cost": solution.cost,
        "iterations": solution.iterations,
        "max_iterations": max_iterations,
        "converged": solution.converged,
        "stopped_at_limit": not solution.converged and solution.iterations >= max_iterations,
    }


def _kernel(settings: dict, default: str = "none", default_scale: float = 1.0) -> Kernel | None:
    """The robust kernel the settings name, ``default`` (and ``default_scale``) where they leave it null."""
    name = default if settings["kernel"] is None else settings["kernel"]
    if name == "none":
        return None
    scale = default_scale if settings["kernel_scale"] is None else settings["kernel_scale"]
    return Kernel(name, scale)


def _warm_kernel(settings: dict, default: str) -> Kernel | None:
    """The warm-start kernel the settings name (``default`` where null), at ``warm_scale``."""
    name = default if settings["warm_kernel"] is None else settings["warm_kernel"]
    if name == "none":
        return None
    return Kernel(name, settings["warm_scale"])


def _anchor(poses, graph: PoseGraph, pose_ids, root: int):
    """Move an initialization (root at the identity) so that the root sits at its pose in the file."""
    where = np.flatnonzero(graph.ids == pose_ids[root])
    if not len(where):
        return poses
    p = graph.poses[where[0]]
    if graph.dim == 2:
        c, s = np.cos(p[2]), np.sin(p[2])
        out = np.column_stack(
            [
                p[0] + c * poses[:, 0] - s * poses[:, 1],
                p[1] + s * poses[:, 0] + c * poses[:, 1],
                poses[:, 2] + p[2],
            ]
        )
        out[:, 2] = wrap(out[:, 2])
        return out
    return se3.from_xyz_quat(p[:3], p[3:]) @ poses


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
        Setting(
            "range_std", None, "m", "recordings: range noise (null: ekf-slam's landmarks profile)", POSITIVE
        ),
        Setting(
            "bearing_std",
            None,
            "rad",
            "recordings: bearing noise (null: ekf-slam's landmarks profile)",
            POSITIVE,
        ),
        Setting(
            "alpha",
            None,
            "",
            "recordings: unicycle input noise (null: ekf-slam's landmarks profile)",
            Vector(4, ge=0.0),
        ),
        Setting(
            "rel_tol",
            1e-5,
            "",
            "stop when the chi-square falls by less than this fraction (GTSAM's default)",
            NON_NEGATIVE,
        ),
    ),
    run=run,
)
