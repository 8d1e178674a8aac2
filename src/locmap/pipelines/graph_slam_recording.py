"""``graph-slam`` on a recording: a pose-landmark graph from its odometry and landmark readings (known
association by id), solved in batch or online in sliding windows (``locmap.slam.graph.incremental``).

Keyframes are taken at every reading epoch (the readings attach to the pose at their time) and at least every
``keyframe_dt`` s of motion; the odometry between keyframes (MR.CLAM: the commanded velocities held between
commands) is integrated with the motion model, its covariance from the ``alpha`` input noise. The map frame is
the start pose. ``mode=batch`` solves the whole graph once at the end; ``mode=online`` re-solves the last
``window`` keyframes and their landmarks every ``solve_every`` s of data and reports those online estimates
(each keyframe's pose right after its update) as the trajectory, the map from a final batch solve, and
``realtime_factor``, the data's duration over the time spent building and solving. Scored as
``ekf-slam``'s (the path after an SE(2) alignment, the map after its fit to the surveyed landmarks); the
estimated map has each landmark's marginal covariance and optimized.g2o the graph (keyframe poses under ids
0..N-1, landmarks after them).

A recording with a ``detections`` stream (Victoria Park's trees: no ids, the laser ahead of the rear axle,
Ackermann odometry) is solved in batch behind EKF-SLAM's data association (``ekf-slam``'s car model, laser
offset and ``detections`` profile): the filter runs over the recording as in ``ekf-slam``, each reading takes
the id of the landmark it was associated with (or started), and the graph keeps the sightings of the
landmarks still confirmed at the end. Readings are moved to the rear axle (range and bearing from the pose
to the laser's point, their covariance through that map's Jacobian), the graph starts from the filter's poses
and map; without ground truth the runner scores the path against the GPS (``gnss_rmse_m``).
"""

from __future__ import annotations

import time

import numpy as np

from ..data.formats.g2o import format_g2o
from ..data.formats.posegraph import PoseGraph
from ..data.recording import LandmarkMap, Recording
from ..errors import SettingsError
from ..geometry.angles import wrap
from ..models.sensors import RangeBearing
from ..slam.ekf_slam import EkfSlam
from ..slam.graph.factors import Values
from ..slam.graph.incremental import GraphBuilder, solve_all, solve_window
from ..slam.graph.solver import marginals
from .base import Result
from .defaults import SLAM_BY_STREAM, SLAM_SENSOR
from .ekf_slam import (
    Motion,
    association,
    laser_offset,
    ranged_readings,
)
from .graph_problem import GraphProblem, optimized_graph, settings_kernel, solver_status
from .odometry import walk
from .readings import event_readings

__all__ = ["rear_axle_reading", "run"]


def run(rec: Recording, settings: dict, rng: np.random.Generator, progress) -> Result:
    """Build and solve the graph of ``rec``; see the module docstring."""
    if "detections" in rec:
        return _run_detections(rec, settings, progress)
    if "landmarks" not in rec:
        raise SettingsError(
            f"recording {rec.name!r}: graph-slam needs a landmarks stream with ids or a detections stream"
        )
    mode = settings["mode"]
    s = _profile("landmarks", settings)
    kernel = settings_kernel(settings, "huber", 3.0)
    options = dict(method=settings["method"], kernel=kernel, rel_tol=settings["rel_tol"])
    start = time.perf_counter()
    g = _OnlineGraph(rec, s, settings, options)
    for step in progress(_epochs(rec, g.motion.stream), desc="graph-slam"):
        g.add(step)
    builder = g.builder
    if len(builder.poses) < 2 or not builder.points:
        raise SettingsError(
            f"recording {rec.name!r} has no odometry and landmark readings to build a graph from"
        )
    online_s = time.perf_counter() - start
    solution, solve_s, (factors, values, ids, cov) = _solve(builder, settings, options)
    t_kf = np.array(builder.times)
    if g.online:
        # an online estimate per epoch; several epochs share a keyframe time: keep the last of each
        t_est, pose = np.array(g.online_t), np.array(g.online_pose)
        keep = np.r_[np.diff(t_est) > 0, True]
        t_est, pose = t_est[keep], pose[keep]
    else:
        t_est, pose = t_kf, values.poses
    duration = float(t_kf[-1] - t_kf[0])
    extra = {
        "mode": mode,
        "solve_s": solve_s,
        "profile": {k: s[k] for k in ("range_std", "bearing_std", "alpha")},
    }
    if g.online:
        extra["online_s"] = online_s
        extra["online_realtime_factor"] = duration / online_s
    status = solver_status(solution, int(settings["max_iterations"]))
    return _result(t_est, pose, (factors, values, ids, cov), status, g.counters, extra)


class _OnlineGraph:
    """The graph as it grows epoch by epoch: keyframes every ``keyframe_dt`` of motion, landmark readings,
    and (``mode=online``) a window solve every ``solve_every`` seconds with the current pose per epoch."""

    def __init__(self, rec: Recording, s: dict, settings: dict, options: dict):
        self.motion = Motion(rec, s)
        self.R = np.diag([s["range_std"] ** 2, s["bearing_std"] ** 2])
        self.settings, self.options = settings, options
        self.online = settings["mode"] == "online"
        self.builder = GraphBuilder()
        self.counters = dict.fromkeys(("readings", "unknown_ids", "window_solves"), 0)
        self.online_t, self.online_pose = [], []
        self.last_kf, self.last_solve, self.moved = -np.inf, -np.inf, False

    def add(self, step) -> None:
        """Add one epoch of ``_epochs``: a motion step or the readings of an event."""
        t, kind, builder, settings = step[0], step[1], self.builder, self.settings
        if kind == "move":
            u, U = self.motion.step(step[2])
            builder.move(self.motion.model, u, U)
            self.moved = True
            if t - self.last_kf < settings["keyframe_dt"]:
                return
            labels, Z = np.zeros(0, dtype=np.int64), np.zeros((0, 2))
        else:
            labels, Z = step[2]
            self.counters["readings"] += len(Z)
            known = labels >= 0
            self.counters["unknown_ids"] += int(np.count_nonzero(~known))
            labels, Z = labels[known], Z[known]
        if self.moved or not builder.times:
            builder.keyframe(t)
            self.last_kf, self.moved = t, False
        if len(Z):
            builder.observe(labels, Z, self.R)
        if self.online and t - self.last_solve >= settings["solve_every"]:
            window = settings["window"]
            if solve_window(builder, window, max_iterations=settings["max_iterations"], **self.options):
                self.counters["window_solves"] += 1
            self.last_solve = t
        if self.online:
            self.online_t.append(t)
            self.online_pose.append(builder.current)


def _profile(kind: str, settings: dict) -> dict:
    """ekf-slam's defaults of the ``kind`` of readings, with the sensor and odometry settings given (not
    null)."""
    given = {k: settings[k] for k in SLAM_SENSOR if settings[k] is not None}
    return {**SLAM_BY_STREAM[kind], **given}


def _run_detections(rec: Recording, settings: dict, progress) -> Result:
    """Batch graph SLAM of a ``detections`` recording behind EKF-SLAM's association (module docstring)."""
    if settings["mode"] != "batch":
        raise SettingsError(f"recording {rec.name!r}: detections (unknown association) need mode=batch")
    s = _profile("detections", settings)
    motion = Motion(rec, s)
    start = time.perf_counter()
    events, final, counters = _front_end(rec, motion, s, progress)
    front_s = time.perf_counter() - start
    builder = _detection_graph(events, final, motion, s, laser_offset(rec), settings["keyframe_dt"])
    if len(builder.poses) < 2 or not builder.points:
        raise SettingsError(
            f"recording {rec.name!r} has no odometry and tree detections to build a graph from"
        )
    kernel = settings_kernel(settings, "huber", 3.0)
    options = dict(method=settings["method"], kernel=kernel, rel_tol=settings["rel_tol"])
    solution, solve_s, (factors, values, ids, cov) = _solve(builder, settings, options)
    t_kf = np.array(builder.times)
    extra = {
        "mode": "batch",
        "association": "ekf-slam (gated nearest neighbour)",
        "front_end_s": front_s,
        "solve_s": solve_s,
        "profile": s,
    }
    status = solver_status(solution, int(settings["max_iterations"]))
    return _result(t_kf, values.poses, (factors, values, ids, cov), status, counters, extra)


def _front_end(rec: Recording, motion: Motion, s: dict, progress):
    """EKF-SLAM over the detections: (events ("move", t, u, U, ekf pose) and ("read", t, ids, Z, ekf pose),
    the confirmed landmarks {id: xy}, counters)."""
    R = np.diag([s["range_std"] ** 2, s["bearing_std"] ** 2])
    slam = EkfSlam(np.zeros(3), np.diag([1e-9, 1e-9, 1e-9]), RangeBearing(offset=laser_offset(rec)), R)
    stream = rec["detections"]
    counters = dict.fromkeys(("readings", "out_of_range", "associated", "discarded"), 0)
    events, next_id = [], 0
    for step in progress(walk(rec, motion.stream, ("detections",)), desc="graph-slam (ekf front end)"):
        if step.u is not None:
            u, U = motion.step(step)
            slam.predict(motion.model, u, U)
            events.append(("move", step.t, u, U, slam.pose))
            continue
        _, Z, inside = ranged_readings(stream, step.index, s, counters)
        Z = Z[inside]
        a = slam.observe_unknown(Z, **association(s, np.pi))
        fresh = np.flatnonzero(a.new)
        slam.labels[a.slots[fresh]] = next_id + np.arange(len(fresh))
        next_id += len(fresh)
        ok = a.slots >= 0
        counters["associated"] += int(np.count_nonzero(ok))
        counters["discarded"] += int(np.count_nonzero(~ok))
        events.append(("read", step.t, slam.labels[a.slots[ok]], Z[ok], slam.pose))
    confirmed = slam.hits >= s["confirm"]
    final = dict(zip(slam.labels[confirmed].tolist(), slam.landmarks[confirmed], strict=True))
    return events, final, counters


def _detection_graph(events, final: dict, motion: Motion, s: dict, offset, kf_dt: float) -> GraphBuilder:
    """The graph of the front end's events: keyframes every ``kf_dt`` of motion at the EKF's poses, the
    confirmed landmarks' readings moved to the rear axle, values from the EKF."""
    R = np.diag([s["range_std"] ** 2, s["bearing_std"] ** 2])
    builder, init, last_kf, moved = GraphBuilder(), [], -np.inf, False
    for kind, t, a, b, pose in events:
        if kind == "move":
            builder.move(motion.model, a, b)
            moved = True
            if t - last_kf < kf_dt:
                continue
        keep = np.isin(a, list(final)) if kind == "read" else np.zeros(0, dtype=bool)
        if moved or not builder.times:
            builder.keyframe(t)
            init.append(pose)
            last_kf, moved = t, False
        init[-1] = pose
        for lid, z in zip(a[keep].tolist(), b[keep], strict=True):
            zb, Rb = rear_axle_reading(z, R, offset)
            builder.observe([lid], zb[None], Rb)
    if len(builder.poses) >= 2 and builder.points:
        builder.set_values(
            Values(np.array(init), np.array([final[i] for i in builder.landmark_ids]).reshape(-1, 2))
        )
    return builder


def _solve(builder: GraphBuilder, settings: dict, options: dict):
    """Solve the whole graph: (solution, seconds spent, (factors, values, landmark ids, landmark marginal
    covariances with pose 0 fixed))."""
    start = time.perf_counter()
    solution = solve_all(builder, max_iterations=settings["max_iterations"], **options)
    solve_s = time.perf_counter() - start
    factors, values = builder.factors(), builder.values()
    ids = np.array(builder.landmark_ids, dtype=np.int64)
    cov = marginals(factors, values, points=range(len(ids)), fixed=(0,), kernel=options["kernel"]).points
    return solution, solve_s, (factors, values, ids, cov)


def _result(t, poses, graph, status: dict, counters: dict, extra: dict) -> Result:
    """The Result of a graph run: poses at times ``t`` in the start pose's frame (scored after an SE(2)
    alignment; no pose covariance: NaN), the solved ``graph`` (factors, values, landmark ids, landmark
    covariances) as the estimated map and optimized.g2o, and the solver's status."""
    factors, values, ids, cov = graph
    counters.update(keyframes=len(values.poses), landmarks=len(ids), sightings=len(factors[1].keys))
    return Result(
        t,
        poses,
        np.full((len(t), 3, 3), np.nan),
        frame="slam",
        alignment="se2",
        landmarks=LandmarkMap(ids, values.points, cov),
        solver=status,
        counters=counters,
        files={"optimized.g2o": format_g2o(_pose_graph(factors, values, ids)).encode("ascii")},
        extra_metrics=extra,
    )


def rear_axle_reading(z, R, offset) -> tuple[np.ndarray, np.ndarray]:
    """A range-bearing reading ``z`` = [r, b] [m, rad] (covariance ``R``) of a sensor mounted at ``offset``
    [x, y, theta] on the robot, as range and bearing from the robot's origin, with the covariance J R J^T
    through the Jacobian of that map (first order)."""
    a = offset[2] + z[1]
    c, s_ = np.cos(a), np.sin(a)
    p = offset[:2] + z[0] * np.array([c, s_])
    q = float(p @ p)
    dp = np.array([[c, -z[0] * s_], [s_, z[0] * c]])  # d p / d [r, b]
    J = np.vstack([p / np.sqrt(q), np.array([-p[1], p[0]]) / q]) @ dp
    return np.array([np.sqrt(q), wrap(np.arctan2(p[1], p[0]))]), J @ R @ J.T


def _epochs(rec: Recording, odometry: str):
    """(t, "move", step) for odometry and (t, "read", (ids, Z)) per reading epoch (all readings of one time
    together), in time order."""
    stream = rec["landmarks"]
    pending, pending_t = [], None
    for step in walk(rec, odometry, ("landmarks",)):
        if step.u is None:
            if pending and step.t != pending_t:
                yield pending_t, "read", _gather(stream, pending)
                pending = []
            pending.append(step.index)
            pending_t = step.t
            continue
        if pending:
            yield pending_t, "read", _gather(stream, pending)
            pending = []
        yield step.t, "move", step
    if pending:
        yield pending_t, "read", _gather(stream, pending)


def _gather(stream, rows):
    parts = [event_readings(stream, i) for i in rows]
    return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])


def _pose_graph(factors, values, ids) -> PoseGraph:
    """The graph as g2o holds it (``graph_slam.optimized_graph``): keyframes 0..N-1, landmark id k as vertex
    N + k, sightings as EDGE_SE2_XY."""
    n = len(values.poses)
    between, sights = factors[0], factors[1]
    pose_ids, mark_ids = np.arange(n), n + ids
    graph = PoseGraph(
        2,
        pose_ids,
        values.poses,
        between.keys,
        between.measurement,
        between.information,
        fixed=np.array([0]),
        landmark_ids=mark_ids,
        landmarks=values.points,
        landmark_edge_ids=np.column_stack([sights.keys[:, 0], mark_ids[sights.keys[:, 1]]]),
        landmark_measurements=sights.measurement,
        landmark_information=sights.information,
        landmark_kind="bearing_range",
    )
    return optimized_graph(graph, GraphProblem(factors, values, np.array([0]), pose_ids, mark_ids), values)
