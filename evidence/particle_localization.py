"""Evidence: particle, grid and range-only localization on real data, default settings throughout.

Tables: pf-localization on every robot of MR.CLAM Dataset7 (position RMSE, heading RMSE, mean NEES, the
time until the estimate stays within 0.5 m of the truth, the final speed and turn-rate scales) for each
particle count asked for; grid-localization on the same robots; range-only on Plaza1 with the EKF and the
particle filter, and the uncalibrated EKF started at the true pose for comparison.

Run: ``python evidence/particle_localization.py [--particles 1000 100000] [--jobs 2] [--only pf|grid|range]
[--robots 1 2 3 4 5] [--init fix|reading|uniform]``; pf rows are printed as they finish, tables at the end.
"""

from __future__ import annotations

import argparse
import os
import time
from concurrent.futures import ProcessPoolExecutor

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from locmap.data.datasets import load_recording  # noqa: E402
from locmap.pipelines.registry import get  # noqa: E402
from locmap.pipelines.runner import score_result  # noqa: E402


def run_one(job: tuple[str, str, int | None, dict]) -> dict:
    """Run pipeline ``name`` on ``dataset`` (robot or None) with ``overrides``; its metrics and extras."""
    name, dataset, robot, overrides = job
    rec = load_recording(dataset, robot=robot) if robot else load_recording(dataset)
    pipeline = get(name)
    t = time.perf_counter()
    res = pipeline.run(rec, pipeline.resolve(overrides), np.random.default_rng(0), lambda it, **k: it)
    m = score_result(res, rec.groundtruth).metrics
    return {
        **m,
        **res.extra_metrics,
        "counters": dict(res.counters),
        "runtime_s": time.perf_counter() - t,
        "robot": robot,
    }


def table(title: str, header: str, rows: list[str]) -> None:
    print(f"\n{title}\n{header}")
    for r in rows:
        print(r)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--particles", type=int, nargs="+", default=[1000])
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--only", choices=("pf", "grid", "range"), default=None)
    parser.add_argument("--robots", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    parser.add_argument("--init", choices=("fix", "reading", "uniform"), default="fix")
    args = parser.parse_args()
    robots = args.robots
    jobs = []
    if args.only in (None, "pf"):
        pf = {"init": args.init}
        jobs += [
            ("pf-localization", "mrclam7", r, {**pf, "particles": n}) for n in args.particles for r in robots
        ]
    if args.only in (None, "grid"):
        jobs += [("grid-localization", "mrclam7", r, {}) for r in robots]
    if args.only in (None, "range"):
        uncalibrated = {"init": "truth", "scale_std": 0, "offset_std": 0, "scale_walk": 0, "offset_walk": 0}
        jobs += [
            ("range-only", "plaza1", None, {"filter": "ekf"}),
            ("range-only", "plaza1", None, {"filter": "pf"}),
            ("range-only", "plaza1", None, {**uncalibrated, "gate": 1.0}),
        ]
    results = []
    with ProcessPoolExecutor(args.jobs) as pool:
        for job, m in zip(jobs, pool.map(run_one, jobs), strict=True):
            if job[0] == "pf-localization":
                print(f"done: particles={job[3]['particles']} {_pf_row(m)}", flush=True)
            results.append(m)
    by = list(zip(jobs, results, strict=True))
    for n in args.particles if args.only in (None, "pf") else []:
        sel = [m for (name, _, _, o), m in by if name == "pf-localization" and o["particles"] == n]
        rows = [_pf_row(m) for m in sel]
        rows.append(_means(sel))
        table(
            f"pf-localization on mrclam7, {n} particles, init={args.init}, default settings",
            "robot  rmse_m  heading_rad  nees_mean  used  outliers  localized_s  stays<0.5m_after_s  k_v     "
            "k_w     c_v     k_s     d_r     runtime_s",
            rows,
        )
    sel = [m for (name, *_), m in by if name == "grid-localization"]
    if sel:
        rows = [
            f"{m['robot']:>5}  {m['ate_rmse_m']:.3f}   {m['heading_rmse_rad']:.3f}     {m['nees_mean']:7.1f} "
            f"{m['runtime_s']:6.0f}"
            for m in sel
        ]
        rows.append(_means(sel))
        table(
            "grid-localization on mrclam7 (0.2 m x 10 deg cells, uniform start), default settings",
            "robot  rmse_m  heading_rad  nees_mean  runtime_s",
            rows,
        )
    sel = [(o, m) for (name, _, _, o), m in by if name == "range-only"]
    if sel:
        rows = [
            f"{_label(o):<34} {m['ate_rmse_m']:.3f}  {m['nees_mean']:7.1f}  {m.get('final_scale', 1.0):.3f}  "
            f"{m.get('final_offset', 0.0):+.3f}  {m['runtime_s']:5.0f}"
            for o, m in sel
        ]
        table(
            "range-only on Plaza1",
            "run                                rmse_m  nees     scale  offset  runtime_s",
            rows,
        )


def _pf_row(m: dict) -> str:
    c = m.get("counters", {})
    cal = "  ".join(f"{m.get('final_' + k, float('nan')):+.3f}" for k in ("k_v", "k_w", "c_v", "k_s", "d_r"))
    return (
        f"{m['robot']:>5}  {m['ate_rmse_m']:.3f}   {m['heading_rmse_rad']:.3f}     {m['nees_mean']:7.2f}  "
        f"{c.get('used', 0):5d}  {c.get('outliers', 0):6d}  {_fmt(m.get('localized_after_s'), 12)}  "
        f"{_fmt(m.get('converged_after_s'))}  {cal}  "
        f"{m['runtime_s']:6.0f}"
    )


def _label(o: dict) -> str:
    if o.get("init") == "truth":
        return "ekf, uncalibrated, true start"
    return f"{o['filter']}, calibrated, window-fix start"


def _fmt(v, width: int = 18) -> str:
    return f"{v:{width}.1f}" if v is not None else f"{'never':>{width}}"


def _means(sel: list[dict]) -> str:
    rmse = np.mean([m["ate_rmse_m"] for m in sel])
    head = np.mean([m["heading_rmse_rad"] for m in sel])
    nees = np.mean([m["nees_mean"] for m in sel])
    return f" mean  {rmse:.3f}   {head:.3f}     {nees:7.2f}"


if __name__ == "__main__":
    main()
