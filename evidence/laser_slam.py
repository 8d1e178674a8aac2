"""Evidence: ``laser-slam`` on the full CARMEN corrected logs (intel, aces, fr079) and on MINES.

Runs as ``locmap run laser-slam --dataset intel-log`` does (default settings, overridden by KEY=VALUE
arguments) and scores as the runner does (``runner.score_result``, SE(2) alignment) against the corrected
poses (a SLAM estimate, not an independent truth): the ATE, RPE at one scan (``scoring.frame_error``) and the
mean RPE at 10 m (``rpe_10m``), the map's agreement and coverage (``laser_maps.grid_scores``), and the
precision and recall of the verified loops. ``--false-loops`` also runs with 5% false loops injected (seed
0) and prints the ATE's growth. MINES has no truth: its map size and whether dead reckoning revisits a
place (comes within 3.6 m of a pose more than 20 s older).
Run: ``python evidence/laser_slam.py [--false-loops] [LOG ...] [KEY=VALUE ...]``.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from locmap.data.datasets import load_recording
from locmap.evaluation.scoring import frame_error
from locmap.geometry import se2
from locmap.pipelines.base import parse_assignment
from locmap.pipelines.laser_maps import grid_scores
from locmap.pipelines.laser_odometry import odometry_increments
from locmap.pipelines.laser_slam import PIPELINE
from locmap.pipelines.runner import score_result

LOGS = ("intel-log", "aces-log", "fr079-log", "mines1")


def main(argv: list[str]) -> int:
    injected = "--false-loops" in argv
    argv = [a for a in argv if a != "--false-loops"]
    logs = [a for a in argv if "=" not in a] or list(LOGS)
    given = dict(parse_assignment(a) for a in argv if "=" in a)
    for name in logs:
        rec = load_recording(name)
        ate = _run(name, rec, PIPELINE.resolve(given))
        if injected and ate is not None:
            bad = _run(name + " +5% false loops", rec, PIPELINE.resolve({**given, "false_loops": 0.05}))
            print(f"  ATE growth with false loops: {100 * (bad / ate - 1):+.1f} %")
        if rec.groundtruth is None:
            print(f"  dead reckoning revisits a place: {_revisits(rec, PIPELINE.resolve(given))}")
    return 0


def _run(label, rec, settings) -> float | None:
    start = time.perf_counter()
    result = PIPELINE.run(rec, settings, np.random.default_rng(0), None)
    seconds = time.perf_counter() - start
    c = result.counters
    print(
        f"{label}: {c['scans']} scans in {seconds:.0f} s, {c['loops']} loops of {c['verified']} verified, "
        f"{c['false_loops_injected']} false injected, map {len(result.point_clouds['map'])} points"
    )
    scores = score_result(result, rec.groundtruth)
    if scores is None:
        return None
    m = scores.metrics
    r1 = frame_error(scores.truth, result.trajectory())
    r10, lp = m["rpe_10m"], m["loops"]
    print(
        f"  ATE (SE(2)) {m['ate_rmse_m']:.3f} m, heading {np.degrees(m['heading_rmse_rad']):.2f} deg; "
        f"RPE 1 scan RMSE {100 * r1['translation_rmse_m']:.2f} cm {np.degrees(r1['rotation_rmse_rad']):.2f} "
        f"deg; RPE 10 m mean {100 * r10['translation_mean_m']:.2f} cm "
        f"{np.degrees(r10['rotation_mean_rad']):.2f} deg"
    )
    g = grid_scores(rec, result, m["T_truth_estimate"])
    print(f"  map: {', '.join(f'{k} {v}' for k, v in g.items() if not isinstance(v, dict | list))}")
    print(
        f"  loops: precision {lp['precision']}, recall {lp['recall']} "
        f"({lp['queries_found']} of {lp['queries']} queries)"
    )
    return m["ate_rmse_m"]


def _revisits(rec, settings) -> bool:
    """Whether dead reckoning comes within 3.6 m of a pose more than 20 s older."""
    steps = odometry_increments(rec, settings)
    poses = np.zeros_like(steps)
    for k in range(1, len(steps)):
        poses[k] = se2.compose(poses[k - 1], steps[k])
    t = rec["scans"].t
    for k in range(len(t)):
        old = t < t[k] - 20.0
        if np.any(np.hypot(*(poses[old, :2] - poses[k, :2]).T) < 3.6):
            return True
    return False


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
