"""APE with Sim(3) alignment on KITTI 00 (4541 poses): locmap against evo's Python API, in the same run.

Prints the best time of several repeats for each and their ratio (locmap / evo; below 1 is faster), once for
the metric on trajectories already loaded and once from the files. Run: python benchmarks/bench_ape.py
"""

from __future__ import annotations

import copy
import sys
import timeit

from evo.core import metrics
from evo.tools import file_interface

from locmap.data.formats.kitti import read_kitti
from locmap.data.paths import data_dir
from locmap.evaluation.metrics import ape

REPEATS = 7


def main() -> int:
    root = data_dir()
    if root is None:
        print("shared datasets not found (set LOCMAP_DATA)")
        return 1
    ref_path, est_path = (str(root / "trajectories" / f"KITTI_00_{name}.txt") for name in ("gt", "ORB"))

    def evo_metric(ref, est):
        est = copy.deepcopy(est)
        est.align(ref, correct_scale=True)
        metric = metrics.APE(metrics.PoseRelation.translation_part)
        metric.process_data((ref, est))
        return metric.get_all_statistics()["rmse"]

    def evo_files():
        return evo_metric(*(file_interface.read_kitti_poses_file(p) for p in (ref_path, est_path)))

    def locmap_files():
        return ape(read_kitti(ref_path), read_kitti(est_path), align="sim3").stats["rmse"]

    ours_ref, ours_est = read_kitti(ref_path), read_kitti(est_path)
    evo_ref, evo_est = (file_interface.read_kitti_poses_file(p) for p in (ref_path, est_path))
    rmse_ours, rmse_evo = ape(ours_ref, ours_est, align="sim3").stats["rmse"], evo_metric(evo_ref, evo_est)
    print(f"KITTI 00, APE Sim(3): rmse locmap {rmse_ours:.9f} m, evo {rmse_evo:.9f} m")
    cases = [
        (
            "metric on loaded trajectories",
            lambda: ape(ours_ref, ours_est, align="sim3"),
            lambda: evo_metric(evo_ref, evo_est),
        ),
        ("read both files + metric", locmap_files, evo_files),
    ]
    for name, ours, theirs in cases:
        t_ours = min(timeit.repeat(ours, number=1, repeat=REPEATS))
        t_evo = min(timeit.repeat(theirs, number=1, repeat=REPEATS))
        ms = f"locmap {1e3 * t_ours:8.2f} ms   evo {1e3 * t_evo:8.2f} ms"
        print(f"{name:32s} {ms}   ratio {t_ours / t_evo:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
