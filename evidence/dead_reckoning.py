"""Evidence for dead reckoning and its calibration (issue 4), on the full real datasets; run by hand.

    python evidence/dead_reckoning.py

Prints: Plaza1 dead reckoning from the first ground-truth pose (RMSE over the 1.9 km run); MR.CLAM Dataset7
per robot, velocity-command calibration by the Kalman filter on the first half against the Vicon ground
truth, and dead reckoning of the second half from its first ground-truth pose, uncalibrated and calibrated;
UMBmark on a simulated robot with known E_d, E_b.
"""

from __future__ import annotations

import tempfile

import numpy as np

from locmap.data.datasets import load_recording
from locmap.models.drives import DifferentialDrive
from locmap.odometry.calibration import calibrate_velocity
from locmap.odometry.umbmark import calibrate, estimate, square_run
from locmap.pipelines import runner
from locmap.pipelines.dead_reckoning import PIPELINE


def run(rec, dataset, **settings) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        return runner.run(PIPELINE, rec, settings, f"{tmp}/out", dataset=dataset, report=False)


def main() -> None:
    m = run(load_recording("plaza1"), "plaza1", init="truth")
    print(
        f"Plaza1 init=truth: ATE RMSE {m['ate_rmse_m']:.2f} m, "
        f"final error {m['final_position_error_m']:.2f} m"
    )
    print(f"  over {m['reference_path_length_m']:.0f} m ({m['error_per_100m']:.2f} m per 100 m)\n")

    print("MR.CLAM Dataset7: calibration on the first half, dead reckoning of the second half (init=truth)")
    head = "robot   s_v            s_omega        b_omega [rad/s]    final uncal/cal [m]  ATE uncal/cal [m]"
    print(head)
    for rec in load_recording("mrclam7"):
        t0, t1 = rec.span
        mid = 0.5 * (t0 + t1)
        s, gt = rec["velocity"], rec.groundtruth
        first = gt.t < mid
        cal = calibrate_velocity(s.t, np.column_stack([s["v"], s["omega"]]), gt.t[first], gt.planar[first])
        second = rec.between(mid, t1 + 1.0)
        raw = run(second, "mrclam7", init="truth")
        fixed = run(second, "mrclam7", init="truth", calibrated=cal.mean.tolist())
        sd = np.sqrt(np.diag(cal.cov))
        p = "  ".join(f"{a:.4f}+-{b:.4f}" for a, b in zip(cal.mean, sd, strict=True))
        print(
            f"{rec.metadata['robot']}       {p}    {raw['final_position_error_m']:6.2f} / "
            f"{fixed['final_position_error_m']:5.2f}      "
            f"{raw['ate_rmse_m']:5.2f} / {fixed['ate_rmse_m']:5.2f}"
        )

    print("\nUMBmark, simulated robot b = 0.34 m, E_d = 1.002, E_b = 0.99, 4 m square, 5 runs per direction")
    actual, nominal = DifferentialDrive(0.34, E_d=1.002, E_b=0.99), DifferentialDrive(0.34)
    noise = {"k": 2e-7, "bump_rate": 0.01, "bump_std": 0.002}
    rng = np.random.default_rng(0)
    drive, results = calibrate(actual, nominal, 4.0, 5, rng, iterations=2, **noise)
    cw = [square_run(actual, drive, 4.0, "cw", rng, **noise) for _ in range(5)]
    ccw = [square_run(actual, drive, 4.0, "ccw", rng, **noise) for _ in range(5)]
    after = estimate(cw, ccw, 4.0, 0.34)
    print(f"  first round: E_d {results[0].E_d:.5f}, E_b {results[0].E_b:.5f}")
    print(f"  after 2 rounds: E_d {drive.E_d:.5f}, E_b {drive.E_b:.5f}")
    print(
        f"  max return error: nominal {results[0].max_return_error:.3f} m, corrected "
        f"{after.max_return_error:.4f} m ({results[0].max_return_error / after.max_return_error:.0f}x)"
    )


if __name__ == "__main__":
    main()
