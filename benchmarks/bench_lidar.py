"""Per-scan LiDAR odometry time and accuracy on simulated 70 000-point sweeps: locmap's numpy ICP against
small_gicp (C++) and KISS-ICP (C++), on the same scans, in the same run.

The scans come from ``locmap.data.sim_lidar``: a 64 x 1100 beam LiDAR at 1.5 m height driving through a
30 x 20 x 4 m hall with pillars and a ramp (``room_scene``) at 1 m/s and 9 deg/s, a sweep every 0.1 s
(0.1 m and 0.9 deg apart), 1 cm range noise, no motion distortion (each sweep from one pose), so that no
method needs deskewing. Each method runs odometry from the first pose with a constant-velocity guess:

- ``locmap gicp s2s``: ``registration.icp`` GICP scan-to-scan, both scans voxel-downsampled at 0.25 m;
- ``locmap p2p s2m``: ``registration.icp`` point-to-point against a ``VoxelHashMap`` (0.5 m voxels, 20
  points each, KISS-ICP's scheme), the scan downsampled at 0.25 m then 0.75 m as KISS does;
- ``small_gicp gicp s2s``: ``small_gicp.align`` GICP at 0.25 m, one thread;
- ``kiss-icp``: ``KissICP.register_frame`` with 0.5 m voxels (its default, range / 100, is 1 m: too coarse
  for the hall, whose long walls leave the pillars to fix the motion along it), deskew off, one thread.

Times are per scan (median and mean of wall time; process CPU time is about the same, every library runs one
thread), accuracy the RPE at one scan (median translation [cm] and rotation [deg]) and the final position
error [m] against the simulated poses. Run: ``python benchmarks/bench_lidar.py [SCANS]`` (default 30);
kiss-icp is optional (``pip install kiss-icp``), its row is skipped without it.
"""

from __future__ import annotations

import sys
import time

import numpy as np
from scipy.spatial.transform import Rotation

from locmap.data.sim_lidar import lidar_scan, room_scene
from locmap.geometry import se3
from locmap.mapping.voxel_map import VoxelHashMap
from locmap.registration import icp, voxel_downsample

VOXEL = 0.5  # m: the scan-to-map voxel of locmap's KISS-like odometry and of KISS-ICP


def sequence(n: int, rng) -> tuple[list[np.ndarray], np.ndarray]:
    """n sweeps and their world-from-sensor poses (n, 4, 4)."""
    planes, boxes = room_scene(seed=0)
    poses = []
    for k in range(n):
        yaw = np.radians(9.0) * 0.1 * k
        T = np.eye(4)
        T[:3, :3] = Rotation.from_euler("z", yaw).as_matrix()
        T[:3, 3] = [-8.0 + 0.1 * k, -6.0 + 0.1 * k * np.sin(yaw), 1.5]
        poses.append(T)
    return [lidar_scan(planes, boxes, T, range_std=0.01, rng=rng) for T in poses], np.array(poses)


def locmap_s2s(scans):
    down = [voxel_downsample(s, 0.25) for s in scans[:1]]
    poses, delta, times = [np.eye(4)], np.eye(4), []
    for k in range(1, len(scans)):
        start = time.perf_counter()
        down.append(voxel_downsample(scans[k], 0.25))
        r = icp(down[k], down[k - 1], delta, method="gicp", max_distance=1.0)
        times.append(time.perf_counter() - start)
        delta = r.T
        poses.append(poses[-1] @ r.T)
    return np.array(poses), times


def locmap_s2m(scans):
    local = VoxelHashMap(VOXEL, max_points=20, max_distance=100.0, dim=3)
    local.update(voxel_downsample(scans[0], 0.5 * VOXEL), np.eye(4))
    poses, delta, times = [np.eye(4)], np.eye(4), []
    for scan in scans[1:]:
        start = time.perf_counter()
        frame = voxel_downsample(scan, 0.5 * VOXEL)
        source = voxel_downsample(frame, 1.5 * VOXEL)
        r = icp(
            source,
            local.points(),
            poses[-1] @ delta,
            method="p2p",
            max_distance=1.0,
            loss="geman_mcclure",
            loss_scale=0.3,
        )
        local.update(frame, r.T)
        times.append(time.perf_counter() - start)
        delta = np.linalg.inv(poses[-1]) @ r.T
        poses.append(r.T)
    return np.array(poses), times


def small_gicp_s2s(scans):
    import small_gicp

    poses, delta, times = [np.eye(4)], np.eye(4), []
    for k in range(1, len(scans)):
        start = time.perf_counter()
        r = small_gicp.align(
            scans[k - 1],
            scans[k],
            delta,
            registration_type="GICP",
            downsampling_resolution=0.25,
            max_correspondence_distance=1.0,
            num_threads=1,
        )
        times.append(time.perf_counter() - start)
        delta = r.T_target_source
        poses.append(poses[-1] @ delta)
    return np.array(poses), times


def kiss(scans):
    from kiss_icp.config import KISSConfig
    from kiss_icp.kiss_icp import KissICP

    config = KISSConfig()
    config.data.deskew, config.data.max_range = False, 100.0
    config.mapping.voxel_size = VOXEL
    config.registration.max_num_threads = 1
    odometry = KissICP(config)
    poses, times = [], []
    for scan in scans:
        start = time.perf_counter()
        odometry.register_frame(scan, np.zeros(len(scan)))
        times.append(time.perf_counter() - start)
        poses.append(odometry.last_pose.copy())
    return np.array(poses), times[1:]


def report(name, poses, times, truth):
    rel_t = se3.relative(truth[:-1], truth[1:])
    rel_e = se3.relative(poses[:-1], poses[1:])
    err = se3.relative(rel_t, rel_e)
    trans = np.linalg.norm(err[:, :3, 3], axis=1)
    rot = Rotation.from_matrix(err[:, :3, :3]).magnitude()
    final = np.linalg.norm(se3.relative(truth[0], truth[-1])[:3, 3] - poses[-1][:3, 3])
    ms = 1e3 * np.asarray(times)
    print(
        f"{name:22s} {np.median(ms):9.1f} {np.mean(ms):9.1f} {100 * np.median(trans):9.2f} "
        f"{np.degrees(np.median(rot)):9.3f} {final:9.3f}"
    )


def main(argv) -> int:
    n = int(argv[0]) if argv else 30
    scans, truth = sequence(n, np.random.default_rng(0))
    print(f"{n} sweeps of {np.mean([len(s) for s in scans]):.0f} points")
    print(f"{'method':22s} {'median ms':>9s} {'mean ms':>9s} {'RPE cm':>9s} {'RPE deg':>9s} {'final m':>9s}")
    methods = {
        "locmap gicp s2s": locmap_s2s,
        "locmap p2p s2m": locmap_s2m,
        "small_gicp gicp s2s": small_gicp_s2s,
        "kiss-icp": kiss,
    }
    for name, method in methods.items():
        try:
            poses, times = method(scans)
        except ImportError as e:
            print(f"{name:22s} skipped ({e})")
            continue
        report(name, poses, times, truth)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
