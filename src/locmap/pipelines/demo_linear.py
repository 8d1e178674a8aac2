"""The demo's linear section: a constant-velocity target seen by a noisy position sensor, filtered by the
Kalman filter and smoothed by Rauch-Tung-Striebel, over seeded Monte Carlo runs of the Gauss-Markov model
(12.2)-(12.4)."""

from __future__ import annotations

import numpy as np

from ..estimation.gaussian import Gaussian
from ..estimation.linear_gaussian import constant_velocity, simulate
from ..estimation.smoother import rts_smooth, run_kalman
from ..evaluation.consistency import average_over_runs, chi2_interval, nees_series
from ..plot import figures
from ..report.html import Section

__all__ = ["linear_section"]


def linear_section(rng: np.random.Generator, steps: int = 100, runs: int = 50) -> tuple[Section, dict]:
    """Run the KF and the RTS smoother on ``runs`` simulated targets; return a report section and metrics."""
    model = constant_velocity(dim=2, dt=1.0, q=0.05, r=2.0)
    prior = Gaussian(np.zeros(4), np.diag([25.0, 25.0, 1.0, 1.0]))
    nees_f, nees_s, nis, err_f, err_s = [], [], [], [], []
    for _ in range(runs):
        x, z = simulate(model, prior, steps, rng)
        kr = run_kalman(model, z, prior)
        xs, Ps = rts_smooth(kr.means_f, kr.covs_f, kr.means_p, kr.covs_p, model.F)
        nees_f.append(nees_series(x - kr.means_f, kr.covs_f))
        nees_s.append(nees_series(x - xs, Ps))
        nis.append(kr.nis)
        err_f.append(np.sum((x[:, :2] - kr.means_f[:, :2]) ** 2, axis=1))
        err_s.append(np.sum((x[:, :2] - xs[:, :2]) ** 2, axis=1))
    t = np.arange(steps, dtype=float)
    metrics = {
        "linear_filter_pos_rmse_m": float(np.sqrt(np.mean(err_f))),
        "linear_smoother_pos_rmse_m": float(np.sqrt(np.mean(err_s))),
        "linear_nees_mean": float(np.mean(nees_f)),
        "linear_nis_mean": float(np.mean(nis)),
    }
    sec = Section(
        "Linear Gauss-Markov model: Kalman filter and RTS smoother",
        [
            f"A constant-velocity target in the plane seen by a position sensor (sigma 2 m), {runs} "
            f"seeded runs of {steps} steps. The filter's NEES (4 dof) and NIS (2 dof), averaged over the "
            "runs, should stay inside their 95% chi-square bands; the smoother, using every measurement, "
            "has the smaller error.",
        ],
        tables=[[["metric", "value"]] + [[k, v] for k, v in metrics.items()]],
    )
    cov = kr.covs_f
    fig = figures.trajectory(
        {"Kalman filter": kr.means_f, "RTS smoother": xs}, x, cov, ellipses=12, title="Last run"
    )
    sec.figures.append(("linear_trajectory", fig, "Last run: filtered and smoothed track, 3-sigma ellipses"))
    err = np.column_stack([x[:, 0] - kr.means_f[:, 0], x[:, 1] - kr.means_f[:, 1]])
    sig = np.sqrt(np.column_stack([cov[:, 0, 0], cov[:, 1, 1]]))
    fig = figures.errors_with_bounds(t, err, sig, ["x [m]", "y [m]"])
    sec.figures.append(("linear_errors", fig, "Last run: filter error with 3-sigma bounds"))
    for name, values, dof in (("NEES", nees_f, 4), ("NIS", nis, 2)):
        lo, hi = chi2_interval(dof, runs, 0.95)
        fig = figures.consistency(t, average_over_runs(np.array(values)), lo, hi, name, dof, runs)
        sec.figures.append(
            (f"linear_{name.lower()}", fig, f"Filter {name} averaged over {runs} runs, 95% band")
        )
    return sec, metrics
