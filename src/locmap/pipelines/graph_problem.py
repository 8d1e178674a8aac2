"""Pose graphs as optimization problems: factors and initial values from a PoseGraph, the solve with the
graph-slam settings (kernels, warm start), the optimized graph, and the solver's status for metrics.json."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..data.formats.posegraph import PoseGraph
from ..errors import SettingsError
from ..geometry import se3
from ..geometry.angles import wrap
from ..slam.graph import factors as fx
from ..slam.graph.initialization import chordal, lago, spanning_tree
from ..slam.graph.kernels import Kernel
from ..slam.graph.solver import Solution, optimize

__all__ = [
    "GraphProblem",
    "INITS",
    "optimized_graph",
    "problem_from_graph",
    "settings_kernel",
    "solve_graph",
    "solver_status",
]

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
    landmark_factors, points = _landmarks(graph, pose_ids, mark_ids, poses, init)
    factors = [between, *landmark_factors]
    return GraphProblem(tuple(factors), fx.Values(poses, points), fixed, pose_ids, mark_ids)


def _landmarks(graph: PoseGraph, pose_ids, mark_ids, poses, init: str) -> tuple[list, np.ndarray]:
    """The landmark factors of ``graph`` and the landmarks' initial values: each at its first sighting from
    the initial poses (``init="file"``: the file's landmarks where it has them)."""
    factors = []
    points = np.zeros((len(mark_ids), graph.dim))
    if len(graph.landmark_edge_ids):
        keys = np.column_stack(
            [
                np.searchsorted(pose_ids, graph.landmark_edge_ids[:, 0]),
                np.searchsorted(mark_ids, graph.landmark_edge_ids[:, 1]),
            ]
        )
        z = graph.landmark_measurements
        kinds = {"bearing_range": fx.BearingRange2D, "xy": fx.PointInPose2D, "xyz": fx.PointInPose3D}
        cls = kinds[graph.landmark_kind]
        factors.append(fx.batch(cls, keys, z, graph.landmark_information))
        xy = (
            np.stack([z[:, 1] * np.cos(z[:, 0]), z[:, 1] * np.sin(z[:, 0])], 1)
            if cls is fx.BearingRange2D
            else z
        )
        _, first = np.unique(keys[:, 1], return_index=True)
        p = poses[keys[first, 0]]
        if graph.dim == 3:
            points[keys[first, 1]] = np.einsum("nij,nj->ni", p[:, :3, :3], z[first]) + p[:, :3, 3]
        else:
            c, s = np.cos(p[:, 2]), np.sin(p[:, 2])
            points[keys[first, 1]] = p[:, :2] + np.stack(
                [c * xy[first, 0] - s * xy[first, 1], s * xy[first, 0] + c * xy[first, 1]], 1
            )
        if init == "file" and len(graph.landmark_ids):
            points[np.searchsorted(mark_ids, graph.landmark_ids)] = graph.landmarks
    return factors, points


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
        landmark_kind="xy" if graph.dim == 2 else "xyz",
        source="",
    )


def solve_graph(graph: PoseGraph, settings: dict) -> tuple[GraphProblem, Solution, float]:
    """Build and optimize ``graph`` with the pipeline's ``settings``: (problem, solution, solve_s), solve_s
    the time of initialization and optimization [s]."""
    kernel = settings_kernel(settings)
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


def settings_kernel(settings: dict, default: str = "none", default_scale: float = 1.0) -> Kernel | None:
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
