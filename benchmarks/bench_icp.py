"""ICP: locmap's numpy/scipy registration against small_gicp (C++, one thread), in the same run.

Cases: the bunny pair bun0 -> bun4 (about 400 points, PCL's settings) and a simulated 70 000-point scan pair
of a room (walls, floor, ceiling, a pillar, a box; 1 cm noise) 0.5 m and 10 deg apart, voxel-downsampled at
0.25 m and 0.1 m. Each method is timed from raw points to the transform (downsampling, neighbours, k-d tree,
iterations) as the best of several repeats in CPU time of this process (robust to other load on the machine;
small_gicp runs one thread), with the same stopping rule (a step below 1e-6 m and 1e-6 rad).
locmap's time includes its covariance; ``backend="small_gicp"`` (locmap's downsampling, small_gicp's solve,
locmap's covariance and fit) is timed too. Prints the times, the ratio (locmap / small_gicp; below 1 is
faster) and each answer's error against the known transform (room) or PCL's (bunny).

Last, ``locmap register`` with its defaults (``registration.files.register_files``: 0.1 m grid, coarse-to-fine
GICP on the small_gicp backend) on a simulated 70 400-point LiDAR pair (``data.sim_lidar``), from identity and
from three starts 10 deg and 0.5 m off the truth: its ``solve_s`` and CPU time against small_gicp's own
``align`` (GICP, its downsampling at the voxel size register reports, its defaults otherwise) from the same
start, and both errors.
Run: python benchmarks/bench_icp.py
"""

from __future__ import annotations

import sys
import tempfile
import time
import timeit
from pathlib import Path

import numpy as np
import small_gicp
from scipy.spatial.transform import Rotation

from locmap.data.formats.pcd import read_pcd
from locmap.data.formats.ply import write_ply
from locmap.data.paths import data_dir
from locmap.data.sim_lidar import lidar_scan, room_scene
from locmap.geometry import se3
from locmap.registration import exp_left, icp, log_left, voxel_downsample
from locmap.registration.files import read_cloud, register_files

REPEATS = 5
TOL = 1e-6  # both stop when a step is below 1e-6 m and 1e-6 rad (locmap's default)
SG_TYPES = {"p2p": "ICP", "p2plane": "PLANE_ICP", "gicp": "GICP"}
PCL_BUNNY = np.array(
    [
        [0.8806, 0.0365, -0.4724, 0.03453],
        [-0.02354, 0.9992, 0.03326, -0.001519],
        [0.4732, -0.01817, 0.8808, 0.04116],
    ]
)


def room_pair(rng, n=70000):
    """A scan of a 12 x 9 x 3 m room with a pillar and a box, and the same surfaces scanned again after a
    motion of 0.5 m and 10 deg: (source, target, T_target_source)."""

    def scan(m):
        face = rng.integers(0, 8, m)
        p = rng.uniform([-6, -4.5, 0], [6, 4.5, 3], (m, 3))
        p[face == 0, 0], p[face == 1, 0], p[face == 2, 1], p[face == 3, 1] = -6, 6, -4.5, 4.5
        p[face == 4, 2], p[face == 5, 2] = 0, 3
        a = p[face == 6, 0]
        p[face == 6, :2] = [1.5, 1.0] + 0.3 * np.column_stack([np.cos(a), np.sin(a)])
        box = np.flatnonzero(face == 7)
        p[box] = rng.uniform([-3, -2, 0], [-2, -1, 1], (len(box), 3))
        axis = rng.integers(0, 3, len(box))
        lo, hi = np.array([-3.0, -2.0, 0.0]), np.array([-2.0, -1.0, 1.0])
        p[box, axis] = np.where(rng.random(len(box)) < 0.5, lo[axis], hi[axis])  # onto one of its faces
        return p + rng.normal(0, 0.01, p.shape)

    T = exp_left(np.concatenate([[0.4, -0.3, 0.05], np.radians(10.0) * np.array([0.1, 0.1, 0.99])]))
    world = scan(n)
    return (world - T[:3, 3]) @ T[:3, :3], scan(n), T


def sg_align(source, target, method, voxel, max_distance, max_iter):
    """small_gicp from raw points: its own downsampling and neighbours, then its registration."""
    if voxel:
        src, _ = small_gicp.preprocess_points(source, voxel, num_neighbors=10)
        tgt, tree = small_gicp.preprocess_points(target, voxel, num_neighbors=10)
    else:
        src, tgt = small_gicp.PointCloud(source), small_gicp.PointCloud(target)
        tree = small_gicp.KdTree(tgt)
        small_gicp.estimate_normals_covariances(tgt, tree, num_neighbors=10)
        small_gicp.estimate_normals_covariances(src, num_neighbors=10)
    result = small_gicp.align(
        tgt,
        src,
        tree,
        registration_type=SG_TYPES[method],
        max_correspondence_distance=max_distance,
        max_iterations=max_iter,
        rotation_epsilon=TOL,
        translation_epsilon=TOL,
    )
    return result.T_target_source


def ours(source, target, method, voxel, max_distance, max_iter, backend="numpy"):
    """locmap from raw points: voxel_downsample, then icp (normals or covariances, iterations, covariance)."""
    if voxel:
        source, target = voxel_downsample(source, voxel), voxel_downsample(target, voxel)
    return icp(
        source,
        target,
        method=method,
        max_distance=max_distance,
        max_iter=max_iter,
        tol_translation=TOL,
        tol_rotation=TOL,
        backend=backend,
    ).T


def error(T, ref):
    """Rotation [deg] and translation [mm] between T and a reference 4x4 (or PCL's 3x4) transform."""
    if ref.shape == (4, 4):
        e = log_left(ref @ np.linalg.inv(T))
        return f"{np.degrees(np.linalg.norm(e[3:])):7.4f} deg {1e3 * np.linalg.norm(e[:3]):7.3f} mm"
    angle = np.degrees(Rotation.from_matrix(T[:3, :3] @ ref[:, :3].T).magnitude())
    return f"{angle:7.4f} deg {1e3 * np.linalg.norm(T[:3, 3] - ref[:, 3]):7.3f} mm"


def main() -> int:
    root = data_dir()
    cases = []
    if root is not None:
        bunny = [read_pcd(root / "icp" / "bunny" / f"{n}.pcd").xyz for n in ("bun0", "bun4")]
        for method in ("p2p", "p2plane", "gicp"):
            cases.append((f"bunny {method}", bunny[0], bunny[1], method, None, 0.05, 50, PCL_BUNNY))
    else:
        print("shared datasets not found (set LOCMAP_DATA): bunny skipped")
    source, target, T = room_pair(np.random.default_rng(0))
    for voxel in (0.25, 0.1):
        for method in ("p2plane", "gicp"):
            cases.append((f"room 70k {method} voxel {voxel}", source, target, method, voxel, 1.0, 50, T))
    print("case                        locmap [ms] small_gicp [ms] ratio  backend=small_gicp [ms]")
    for name, src, tgt, method, voxel, dist, iters, ref in cases:
        args = (src, tgt, method, voxel, dist, iters)
        t_ours = min(
            timeit.repeat(lambda a=args: ours(*a), number=1, repeat=REPEATS, timer=time.process_time)
        )
        t_sg = min(
            timeit.repeat(lambda a=args: sg_align(*a), number=1, repeat=REPEATS, timer=time.process_time)
        )
        t_back = min(
            timeit.repeat(
                lambda a=args: ours(*a, backend="small_gicp"),
                number=1,
                repeat=REPEATS,
                timer=time.process_time,
            )
        )
        print(f"{name:28s}{1e3 * t_ours:11.1f} {1e3 * t_sg:15.1f} {t_ours / t_sg:5.2f} {1e3 * t_back:24.1f}")
        print(f"{'':28s}error: locmap {error(ours(*args), ref)}, small_gicp {error(sg_align(*args), ref)}")
    register_defaults()
    return 0


def register_defaults() -> None:
    """``register_files`` defaults against small_gicp.align on a simulated LiDAR pair (module docstring)."""
    planes, boxes = room_scene(seed=1)
    rng = np.random.default_rng(3)
    T_a, T_b = np.eye(4), se3.exp([0.3, 0.1, 0.0, 0.0, 0.0, np.radians(3.0)])
    T_a[2, 3] = T_b[2, 3] = 1.5
    a, b = (lidar_scan(planes, boxes, T, range_std=0.01, rng=rng) for T in (T_a, T_b))
    truth = se3.relative(T_a, T_b)
    starts = {"identity": np.eye(4)}
    for i, axis in enumerate(np.eye(3)):
        starts[f"10 deg 0.5 m #{i}"] = se3.exp(np.r_[0.5 * axis[[1, 2, 0]], np.radians(10.0) * axis]) @ truth
    print("\nlocmap register defaults, 70 400-point sim pair (ms): solve_s, small_gicp wall, CPU both, ratio")
    with tempfile.TemporaryDirectory() as tmp:
        paths = Path(tmp) / "b.ply", Path(tmp) / "a.ply"
        write_ply(paths[0], b, binary=True)
        write_ply(paths[1], a, binary=True)
        reading = min(
            timeit.repeat(lambda: [read_cloud(p) for p in paths], number=1, timer=time.process_time)
        )
        for name, T0 in starts.items():
            cpu = time.process_time()
            out = register_files(*paths, T0)
            cpu = time.process_time() - cpu - reading  # solve_s does not count the reading either
            sg, sg_cpu = time.perf_counter(), time.process_time()
            theirs = small_gicp.align(
                a, b, T0, registration_type="GICP", downsampling_resolution=out["voxel"]
            )
            sg, sg_cpu = time.perf_counter() - sg, time.process_time() - sg_cpu
            ours_err, sg_err = (
                error(np.array(out["T_target_source"]), truth),
                error(theirs.T_target_source, truth),
            )
            print(f"{name:18s} {1e3 * out['solve_s']:7.1f} {1e3 * sg:7.1f}  CPU {1e3 * cpu:7.1f} "
                  f"{1e3 * sg_cpu:7.1f}  {cpu / sg_cpu:5.2f}  voxel {out['voxel']} m")  # fmt: skip
            print(f"{'':18s} error: register {ours_err}, small_gicp {sg_err}")


if __name__ == "__main__":
    sys.exit(main())
