"""Evidence for locmap.positioning on real data: prints the numbers of the four snapshot pipelines.

Run: python evidence/positioning.py  (uses LOCMAP_DATA or ../shared/data; about a minute)
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from locmap.data.datasets import load_recording
from locmap.pipelines import runner
from locmap.pipelines.registry import get


def run(name, rec, folder, **settings):
    return runner.run(
        get(name), rec, settings, Path(folder) / name, dataset="evidence", report=False, force=True
    )


def main():
    tmp = Path(tempfile.mkdtemp(prefix="locmap-evidence-positioning-"))
    plaza = load_recording("plaza1")
    print("trilateration on plaza1 (all settings default)")
    for label, settings in (("calibrated range model", {}), ("range model ignored", {"range_model": "none"})):
        m = run("trilateration", plaza, tmp / label.replace(" ", "_"), **settings)
        print(
            f"  {label:24s} RMSE {m['ate_rmse_m']:.3f} m  max {m['ate_max_m']:.2f} m  solved "
            f"{m['fraction_epochs_solved']:.1%} of {m['counters']['epochs']} range epochs  "
            f"NEES {m['nees_mean']:.2f}"
        )
        if settings == {}:
            print(
                f"  {'':24s} range scale {m['range_scale']:.4f} +- {m['scale_sd']:.4f}, offset "
                f"{m['range_offset_m']:.3f} +- {m['offset_sd']:.3f} m, odometry heading offset "
                f"{m['heading_offset_rad']:.4f} rad, range sigma {m['range_sigma_m']:.3f} m"
            )
    b = plaza["beacons"]
    inside = plaza.groundtruth.covers(b.t)
    pos = plaza.groundtruth.interpolate(b.t[inside]).planar[:, :2]
    true = np.linalg.norm(pos - plaza.beacons.xy[plaza.beacons.index(b["id"][inside])], axis=1)
    s, o = np.linalg.lstsq(np.column_stack([true, np.ones_like(true)]), b["range"][inside])[0]
    print(
        f"  (for comparison, measured on true range by regression with the ground truth: scale {s:.4f}, "
        f"offset {o:.3f} m)"
    )

    robots = load_recording("mrclam7")
    for name in ("beacon-pose", "triangulation"):
        print(f"{name} on mrclam7 (each robot, default settings), RMSE against Vicon")
        for rec in robots:
            m = run(name, rec, tmp / f"{name}-{rec.metadata['robot']}")
            print(
                f"  robot {rec.metadata['robot']}: RMSE {m['ate_rmse_m']:.3f} m  heading RMSE "
                f"{m['heading_rmse_rad']:.3f} rad  solved {m['fraction_epochs_solved']:.1%} of "
                f"{m['counters']['epochs']} epochs ({m['counters']['epochs_solved']})  "
                f"NEES {m['nees_mean']:.2f}"
            )

    android = load_recording("android2021")
    print("gnss-wls on android2021 (7 epochs)")
    variants = (
        ("default (Cauchy 2.3849, scaled sigmas)", {}),
        ("Cauchy 2.3849, reported sigmas", {"sigma_scale": "reported"}),
        ("Huber 1.345, scaled sigmas", {"loss": "huber", "loss_scale": 1.345}),
        ("plain weighted LS", {"loss": "none"}),
        ("Cauchy 1, reported (tuned here)", {"loss_scale": 1.0, "sigma_scale": "reported"}),
    )
    for label, settings in variants:
        m = run("gnss-wls", android, tmp / f"gnss-{len(settings)}-{label.split()[0]}", **settings)
        print(
            f"  {label:40s} horizontal RMSE {m['horizontal_rmse_m']:.3f} m  "
            f"p95 {m['horizontal_p95_m']:.3f} m  vertical RMSE {m['vertical_rmse_m']:.2f} m "
            f"(mean {m['vertical_mean_m']:+.2f})  HDOP {m['hdop_mean']:.2f}  "
            f"sigma scale {m['sigma_scale_mean']:.2f}"
        )
    print("  gnss_lib_py's figure (about 1.7 m) drops the first epoch; on the last 6 epochs:")
    six = android.between(android["pseudoranges"].t[1], android.span[1] + 1.0)
    for label, settings in variants:
        m = run("gnss-wls", six, tmp / f"six-{len(settings)}-{label.split()[0]}", **settings)
        print(f"  {label:40s} horizontal RMSE {m['horizontal_rmse_m']:.3f} m")
    print(f"(run folders under {tmp})")


if __name__ == "__main__":
    main()
