"""The ``laser-odometry`` pipeline: 2-D ICP over a recording's laser scans, from the raw odometry's guess.

Each scan k (its beams in [``min_range``, ``max_range``) as points, ``registration.scan_points``) is
registered by ``registration.icp`` (``method``, point-to-line by default) either onto scan k - 1
(``mode="scan-to-scan"``) or onto a local ``VoxelHashMap`` of the scans registered so far
(``mode="scan-to-map"``, KISS-ICP's scheme), starting from the raw odometry increment: the loader's
``odometry_increment`` (CARMEN: the last ODOM before scan k relative to the reset after scan k - 1) or the
differential drive integrated from wheel ticks (MINES). Only these increments and the scans are read: the
poses the logs carry (the answer in the corrected logs) never reach the estimate. Registration is coarse to
fine: the gate ``max_distance`` [m] halves ``stages`` - 1 times. Where ICP fails (too few pairs) or moves
the guess by more than ``max_correction`` (m or rad), the odometry increment is kept and counted.

Covariance: ICP's covariance of T_target_source (left perturbation delta in the target frame) is taken to
the increment z = X_{k-1}^-1 X_k (for scan-to-map through the adjoint of X_{k-1}^-1, z's perturbation then
being Ad(X_{k-1}^-1) delta), then to z's [x, y, theta] by J = [[1, 0, -z_y], [0, 1, z_x], [0, 0, 1]], and
propagated along the path, P_k = J_a P_{k-1} J_a^T + J_b P_z J_b^T (``se2.compose_jacobians``). The
map-frame registrations are treated as independent increments, which ignores the map's own correlation.

The estimate starts at the origin: frame ``odom``, alignment ``origin``. ``point_clouds["map"]`` is every
scan at its estimated pose, voxel-downsampled at ``map_voxel`` (z = 0).
"""

from __future__ import annotations

import numpy as np

from ..data.recording import Recording
from ..errors import GeometryError, SettingsError
from ..geometry import se2
from ..mapping.voxel_map import VoxelHashMap
from ..models.drives import DifferentialDrive
from ..registration import METHODS, icp, scan_points, voxel_downsample
from .base import Pipeline, Result, Setting
from .kinds import NON_NEGATIVE, POSITIVE, Choice, Integer, Vector

MODES = ("scan-to-scan", "scan-to-map")


def run(rec: Recording, settings: dict, rng: np.random.Generator, progress) -> Result:
    """Laser odometry over ``rec``'s scans (see the module docstring)."""
    if "scans" not in rec:
        raise SettingsError(f"recording {rec.name!r} has no laser scans")
    if settings["mode"] not in MODES:
        raise SettingsError(f"mode must be one of {MODES}, got {settings['mode']!r}")
    scans = rec["scans"]
    guesses = odometry_increments(rec, settings)
    clouds = [_cloud(scans, k, settings) for k in range(len(scans))]
    poses, covs, counts = _register(clouds, guesses, settings, progress)
    world = [c @ se2.to_matrix(p)[:2, :2].T + p[:2] for c, p in zip(clouds, poses, strict=True)]
    cloud = voxel_downsample(np.concatenate(world), float(settings["map_voxel"]))
    return Result(
        scans.t,
        poses,
        covs,
        frame="odom",
        alignment="origin",
        point_clouds={"map": np.column_stack([cloud, np.zeros(len(cloud))])},
        counters={"scans": len(scans), "mode": settings["mode"], **counts},
        extra_metrics={"path_length_m": float(np.sum(np.hypot(*np.diff(poses[:, :2], axis=0).T)))},
    )


def odometry_increments(rec: Recording, settings: dict) -> np.ndarray:
    """The raw odometry motion (N, 3) into each scan from the one before: the scans' ``odometry_increment``,
    else the differential drive over the wheel ticks read at the scans (row 0 zero)."""
    scans = rec["scans"]
    if "odometry_increment" in scans.fields:
        return np.asarray(scans["odometry_increment"], dtype=float)
    if "ticks" not in rec:
        raise SettingsError(f"recording {rec.name!r}: no odometry increments or wheel ticks for the scans")
    ticks, meta = rec["ticks"], rec.metadata
    counts = np.column_stack([ticks["left"], ticks["right"]]).astype(float)
    at = np.column_stack([np.interp(scans.t, ticks.t, counts[:, j]) for j in range(2)])
    drive = DifferentialDrive(meta["wheel_base_m"], meta["wheel_radius_m"], meta["ticks_per_revolution"])
    body = drive.forward(drive.wheels_from_ticks(np.diff(at, axis=0)))  # [ds, dtheta] per scan
    out = np.zeros((len(scans), 3))
    out[1:] = se2.exp(np.column_stack([body[:, 0], np.zeros(len(body)), body[:, 1]]))  # along the arc
    return out


def _cloud(scans, k: int, settings: dict) -> np.ndarray:
    points = scan_points(
        scans.row(k)["ranges"],
        float(scans["angle_min"][k]),
        float(scans["angle_increment"][k]),
        max_range=float(settings["max_range"]),
        min_range=float(settings["min_range"]),
    )
    voxel = float(settings["voxel"])
    return voxel_downsample(points, voxel) if voxel > 0 else points


def _register(clouds, guesses, settings, progress):
    """Poses (N, 3), covariances (N, 3, 3) and counts of scans ICP could not register."""
    n = len(clouds)
    poses, covs = np.zeros((n, 3)), np.zeros((n, 3, 3))
    to_map = settings["mode"] == "scan-to-map"
    local = VoxelHashMap(
        float(settings["map_voxel"]), int(settings["map_points"]), float(settings["map_distance"]), dim=2
    )
    if n and to_map:
        local.update(clouds[0], np.eye(3))
    failed = rejected = 0
    steps = range(1, n) if progress is None else progress(range(1, n), total=n - 1, desc="laser-odometry")
    for k in steps:
        guess = guesses[k]
        if to_map:
            target, init = local.points(), se2.compose(poses[k - 1], guess)
        else:
            target, init = clouds[k - 1], guess
        solved = _solve(clouds[k], target, init, settings)
        if solved is None:
            failed += 1
            z, cov_z = guess, np.diag(np.square(np.asarray(settings["odometry_std"], dtype=float)))
        else:
            T, cov = solved
            z = se2.relative(poses[k - 1], T) if to_map else T
            if to_map:
                ad = _adjoint(se2.inverse(poses[k - 1]))
                cov = ad @ cov @ ad.T
            if np.any(np.abs(se2.relative(guess, z)) > float(settings["max_correction"])):
                rejected += 1
                z, cov = guess, np.diag(np.square(np.asarray(settings["odometry_std"], dtype=float)))
            else:
                j = np.array([[1.0, 0.0, -z[1]], [0.0, 1.0, z[0]], [0.0, 0.0, 1.0]])
                cov = j @ cov @ j.T
            cov_z = cov
        poses[k] = se2.compose(poses[k - 1], z)
        ja, jb = se2.compose_jacobians(poses[k - 1], z)
        covs[k] = ja @ covs[k - 1] @ ja.T + jb @ cov_z @ jb.T
        if to_map:
            local.update(clouds[k], se2.to_matrix(poses[k]))
    return poses, covs, {"icp_failed": failed, "icp_rejected": rejected}


def _solve(source, target, init, settings):
    """(pose [x, y, theta] of T_target_source, its 3x3 covariance) by coarse-to-fine ICP, None on failure."""
    T = se2.to_matrix(init)
    gate = float(settings["max_distance"])
    reg = None
    try:
        for _ in range(max(int(settings["stages"]), 1)):
            reg = icp(
                source,
                target,
                T,
                method=settings["method"],
                max_distance=gate,
                max_iter=int(settings["max_iter"]),
                loss=None if settings["loss"] == "none" else settings["loss"],
                k=int(settings["k"]),
            )
            T, gate = reg.T, gate / 2.0
    except GeometryError:
        return None
    return se2.from_matrix(reg.T), reg.cov


def _adjoint(pose) -> np.ndarray:
    """Ad_T (3x3) of an SE(2) pose on [x, y, theta]: T Exp(d) T^-1 = Exp(Ad_T d), Ad = [[R, (t_y, -t_x)],
    [0, 1]]."""
    c, s = np.cos(pose[2]), np.sin(pose[2])
    return np.array([[c, -s, pose[1]], [s, c, -pose[0]], [0.0, 0.0, 1.0]])


PIPELINE = Pipeline(
    "laser-odometry",
    "2-D ICP laser odometry (scan-to-scan or scan-to-map) from the raw odometry's guess, with covariance",
    settings=(
        Setting("mode", "scan-to-map", "", '"scan-to-scan" or "scan-to-map" (voxel hash)', Choice(*MODES)),
        Setting("method", "p2plane", "", 'ICP: "p2p", "p2plane" (point-to-line), "gicp"', Choice(*METHODS)),
        Setting("max_distance", 1.0, "m", "correspondence gate of the first ICP stage", POSITIVE),
        Setting("stages", 2, "", "ICP stages, the gate halving at each", Integer(ge=1)),
        Setting("max_iter", 30, "", "ICP iterations per stage", Integer(ge=1)),
        Setting(
            "loss",
            "cauchy",
            "",
            'robust loss: "none", "huber", "cauchy" or "geman_mcclure"',
            Choice("none", "huber", "cauchy", "geman_mcclure"),
        ),
        Setting("k", 5, "", "neighbours for the normals", Integer(ge=2)),
        Setting("min_range", 0.05, "m", "shorter returns are dropped", NON_NEGATIVE),
        Setting("max_range", 30.0, "m", "returns at or beyond it are dropped (no echo)", POSITIVE),
        Setting("voxel", 0.0, "m", "downsample each scan to this grid (0: keep all beams)", NON_NEGATIVE),
        Setting("map_voxel", 0.1, "m", "voxel of the local map and of the final map", POSITIVE),
        Setting("map_points", 2, "", "points kept per local-map voxel", Integer(ge=1)),
        Setting(
            "map_distance",
            15.0,
            "m",
            "local-map cells farther than this from the robot are dropped",
            POSITIVE,
        ),
        Setting("max_correction", 0.5, "m, rad", "ICP moving the guess by more is rejected", POSITIVE),
        Setting("odometry_std", [0.05] * 3, "m, m, rad", "increment noise without ICP", Vector(3, gt=0.0)),
    ),
    run=run,
)
