"""The demo's UMBmark section: a simulated differential drive with systematic errors E_d, E_b runs the
bidirectional square test, is corrected by Borenstein and Feng's estimates, and runs it again."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from ..models.drives import DifferentialDrive
from ..odometry.umbmark import calibrate, estimate, square_run
from ..report.html import Section

__all__ = ["umbmark_section"]


def umbmark_section(
    rng: np.random.Generator, E_d: float = 1.002, E_b: float = 0.99, side: float = 4.0, runs: int = 5
) -> tuple[Section, dict]:
    """UMBmark before and after calibration on a robot with b = 0.34 m; a report section and metrics."""
    noise = {"k": 2e-7, "bump_rate": 0.01, "bump_std": 0.002}
    actual, nominal = DifferentialDrive(0.34, E_d=E_d, E_b=E_b), DifferentialDrive(0.34)
    before = {
        d: [square_run(actual, nominal, side, d, rng, **noise) for _ in range(runs)] for d in ("cw", "ccw")
    }
    drive, _ = calibrate(actual, nominal, side, runs, rng, iterations=2, **noise)
    after = {
        d: [square_run(actual, drive, side, d, rng, **noise) for _ in range(runs)] for d in ("cw", "ccw")
    }
    res0 = estimate(before["cw"], before["ccw"], side, 0.34)
    res1 = estimate(after["cw"], after["ccw"], side, 0.34)
    metrics = {
        "umbmark_E_d_true": E_d,
        "umbmark_E_d_estimate": drive.E_d,
        "umbmark_E_b_true": E_b,
        "umbmark_E_b_estimate": drive.E_b,
        "umbmark_return_error_before_m": res0.max_return_error,
        "umbmark_return_error_after_m": res1.max_return_error,
    }
    fig = Figure(figsize=(11, 5))
    for ax, runs_by_dir, title in zip(
        fig.subplots(1, 2), (before, after), ("nominal odometry", "calibrated"), strict=True
    ):
        for i, (direction, rs) in enumerate(runs_by_dir.items()):
            for j, r in enumerate(rs):
                ax.plot(
                    *r.true_path[:, :2].T,
                    color=f"C{i}",
                    lw=0.8,
                    label=f"true path, {direction}" if j == 0 else None,
                )
            ends = np.array([r.return_error for r in rs])
            ax.plot(*ends.T, "x", color=f"C{i}", label=f"return errors, {direction}")
        ax.plot([0, side, side, 0, 0], [0, 0, side, side, 0], "k--", lw=0.8, label="odometry's square")
        ax.plot(*np.vstack([[0, 0], [0, -side], [side, -side], [side, 0], [0, 0]]).T, "k--", lw=0.8)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(title)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="center")
    sec = Section(
        "UMBmark: systematic odometry errors and their correction",
        [
            f"A differential drive with unequal wheel diameters (E_d = {E_d}) and a wrong wheelbase "
            f"(E_b = {E_b}) drives {side:g} m squares by its odometry, {runs} times each way, with slip and "
            "bumps. Borenstein and Feng's formulas turn the centres of gravity of the return errors into "
            "estimates of E_d and E_b (two rounds of test and correction); the corrected robot runs again.",
        ],
        tables=[[["metric", "value"]] + [[k, v] for k, v in metrics.items()]],
    )
    sec.figures.append(("umbmark", fig, "Square paths and return errors before and after calibration"))
    return sec, metrics
