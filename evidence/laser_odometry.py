"""Evidence: ``laser-odometry`` on the full CARMEN corrected logs (intel, aces, fr079) and on MINES.

Runs the same as ``locmap run laser-odometry --dataset intel-log`` (and aces-log, fr079-log, mines1) with
default settings, and scores as the runner does (``runner.score_result``, alignment origin) against the
corrected poses (a SLAM estimate, not an independent truth): RPE at one scan (translation and rotation,
median and RMSE), the KITTI segment errors over 10..50 m (translation as a percentage of the length,
rotation in deg/m) and the ATE after aligning the first pose. Also the raw odometry increments' own RPE at
one scan, the baseline ICP improves on. MINES has no truth: its path length, its start-to-end gap and its
map size are printed, and with ``--out DIR`` the trajectory over the map is drawn for each log
(DIR/laser_odometry_<log>.png).
Run: ``python evidence/laser_odometry.py [--out DIR] [LOG ...] [KEY=VALUE ...]``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from locmap.data.datasets import load_recording
from locmap.geometry import se2
from locmap.geometry.angles import wrap
from locmap.pipelines.base import parse_assignment
from locmap.pipelines.laser_odometry import PIPELINE
from locmap.pipelines.runner import score_result

LOGS = ("intel-log", "aces-log", "fr079-log", "mines1")


def main(argv: list[str]) -> int:
    out = None
    if "--out" in argv:
        i = argv.index("--out")
        out, argv = Path(argv[i + 1]), argv[:i] + argv[i + 2 :]
    logs = [a for a in argv if "=" not in a] or list(LOGS)
    settings = PIPELINE.resolve(dict(parse_assignment(a) for a in argv if "=" in a))
    for name in logs:
        rec = load_recording(name)
        start = time.perf_counter()
        result = PIPELINE.run(rec, settings, None, None)
        seconds = time.perf_counter() - start
        n = len(result.t)
        print(f"{name}: {n} scans, {seconds:.1f} s ({1e3 * seconds / n:.1f} ms a scan), {result.counters}")
        scores = score_result(result, rec.groundtruth)
        if scores is not None:
            m = scores.metrics
            r, k = m["rpe_1_frame"], m["kitti"]
            print(
                f"  RPE at 1 scan: median {100 * r['translation_median_m']:.2f} cm "
                f"{np.degrees(r['rotation_median_rad']):.3f} deg, "
                f"RMSE {100 * r['translation_rmse_m']:.2f} cm {np.degrees(r['rotation_rmse_rad']):.3f} deg"
            )
            if k is not None:
                print(
                    f"  KITTI 10..50 m: {100 * k['translation_error']:.2f} % of length, "
                    f"{np.degrees(k['rotation_error_rad_per_m']):.4f} deg/m over {k['segments']} segments"
                )
            print(f"  ATE (origin aligned) {m['ate_rmse_m']:.3f} m over {m['reference_path_length_m']:.0f} m")
            _raw_baseline(rec)
        path = result.extra_metrics["path_length_m"]
        gap = float(np.hypot(*(result.mean[-1, :2] - result.mean[0, :2])))
        print(f"  path {path:.1f} m, start-to-end {gap:.2f} m, map {len(result.point_clouds['map'])} points")
        if out is not None:
            out.mkdir(parents=True, exist_ok=True)
            _figure(name, result, rec).savefig(
                out / f"laser_odometry_{name}.png", dpi=110, bbox_inches="tight"
            )
    return 0


def _raw_baseline(rec) -> None:
    """RPE at one scan of the raw odometry increments against the corrected motion."""
    s = rec["scans"]
    if "odometry_increment" not in s.fields:
        return
    d = s["odometry_increment"][1:] - se2.relative(s["pose"][:-1], s["pose"][1:])
    print(
        f"  raw odometry RPE at 1 scan: median {100 * np.median(np.hypot(d[:, 0], d[:, 1])):.2f} cm "
        f"{np.degrees(np.median(np.abs(wrap(d[:, 2])))):.3f} deg"
    )


def _figure(name, result, rec) -> Figure:
    fig = Figure(figsize=(7, 7))
    ax = fig.subplots()
    cloud = result.point_clouds["map"]
    ax.scatter(cloud[:, 0], cloud[:, 1], s=0.2, c="0.3", label="map")
    ax.plot(result.mean[:, 0], result.mean[:, 1], "tab:blue", lw=1, label="laser odometry")
    if rec.groundtruth is not None:
        p = rec.groundtruth.planar
        q = se2.relative(np.broadcast_to(p[0], p.shape), p)  # in the first pose's frame, as the estimate
        ax.plot(q[:, 0], q[:, 1], "tab:orange", lw=0.8, label="corrected poses")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"laser-odometry on {name}")
    ax.legend(loc="best")
    return fig


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
