"""Run a pipeline on a Recording and write its outputs atomically into a run folder.

A run folder receives, from the Result's description of what it estimates (``base.Result``):
estimate.tum (in the estimate's frame and dimension), estimate.npz (t, mean, cov, state_labels, cov_labels,
kind, frame, alignment, origin), groundtruth.tum (the truth at the scored epochs, in the truth's frame and the
estimate's dimension), states.npz (non-pose states), landmarks.csv (an estimated map), metrics.json (the
scores of ``locmap.evaluation.scoring``, verdicts, counters, settings), report.html with its PNG figures
(unless ``report=False``) and whatever other files the pipeline adds. Everything is
written into a temporary folder beside the target and renamed into place only when the run succeeded, so a
failed or interrupted run never damages what was there.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Iterable, Sequence
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..atomic import output_folder
from ..data.formats.landmarks import format_landmarks
from ..data.formats.occupancy_map import write_map
from ..data.formats.ply import write_ply
from ..data.formats.tum import format_tum
from ..data.recording import Recording
from ..data.trajectory import Trajectory
from ..errors import DivergenceError, SettingsError
from ..evaluation import scoring
from ..evaluation.consistency import chi2_interval
from ..evaluation.scoring import verdicts
from ..plot import figures
from ..report.html import Section, write_report
from ..report.labels import metric_rows
from .base import Pipeline, Result
from .laser_maps import grid_scores
from .profiles import Profile, profile_of, resolve_with_profile

__all__ = ["check_finite", "progress_bar", "run", "score_result", "stage", "staging", "write_json"]


def run(
    pipeline: Pipeline,
    recordings: Recording | Sequence[Recording],
    settings: dict,
    out: Path,
    *,
    dataset: str,
    robot: str | None = None,
    seed: int = 0,
    force: bool = False,
    report: bool = True,
    progress: bool = False,
    profile: Profile | None = None,
) -> dict:
    """Run ``pipeline`` on one Recording (or several, into ``robotN/``), write ``out``; return metrics.

    ``settings`` override the platform ``profile`` (None: the profile the recording names, ``profile_of``),
    which overrides the pipeline's neutral defaults; metrics.json says under ``platform_profile`` which
    settings the profile gave and how each was obtained."""
    recs = [recordings] if isinstance(recordings, Recording) else list(recordings)
    resolved, used = resolve_with_profile(
        pipeline, settings, profile or profile_of(recs[0] if recs else None)
    )
    with staging(out, force) as tmp:
        if isinstance(recordings, Recording):
            if pipeline.joint:
                raise SettingsError(
                    f"pipeline {pipeline.name!r} estimates all robots at once: use --robot all"
                )
            metrics = _run_one(pipeline, recordings, resolved, tmp, dataset, robot, seed, report, progress)
            metrics["platform_profile"] = used
            write_json(tmp / "metrics.json", metrics)
        else:
            per_robot = {}
            if pipeline.joint:
                start = time.perf_counter()
                rng = np.random.default_rng(seed)
                with stage(progress, f"running {pipeline.name}"):
                    results = pipeline.run(list(recordings), resolved, rng, progress_bar(progress))
                runtime = time.perf_counter() - start
            for i, rec in enumerate(recordings):
                name = rec.metadata.get("robot", rec.name)
                sub = tmp / f"robot{name}"
                sub.mkdir()
                args = (pipeline, rec, resolved, sub, dataset, str(name), seed, report, progress)
                if pipeline.joint:
                    per_robot[sub.name] = _write_one(*args, results[i], runtime)
                else:
                    per_robot[sub.name] = _run_one(*args)
            metrics = _aggregate(pipeline, dataset, resolved, per_robot)
            metrics["platform_profile"] = used
            write_json(tmp / "metrics.json", metrics)
    return metrics


def staging(out: Path, force: bool = False):
    """A temporary folder that becomes the run folder ``out`` if the block completes (see
    ``atomic.output_folder``: ``force`` replaces only a previous run folder, one that holds metrics.json)."""
    return output_folder(out, force, marker="metrics.json")


def progress_bar(enabled: bool):
    """A function wrapping an iterable in a progress bar on stderr when ``enabled`` and stderr is a TTY."""

    def wrap(iterable: Iterable, total: int | None = None, desc: str = ""):
        if not (enabled and sys.stderr.isatty()):
            return iterable
        from tqdm import tqdm

        return tqdm(iterable, total=total, desc=desc, file=sys.stderr, leave=False, mininterval=0.2)

    return wrap


@contextmanager
def stage(enabled: bool, what: str):
    """Show the step ``what`` (loading, writing the report) on stderr while the block runs, then its time:
    ``what ...`` becomes ``what: 1.2 s``. Silent unless ``enabled`` and stderr is a TTY, like the bars."""
    if not (enabled and sys.stderr.isatty()):
        yield
        return
    print(f"{what} ...", end="", file=sys.stderr, flush=True)
    start = time.perf_counter()
    try:
        yield
    finally:
        print(f"\r\033[K{what}: {time.perf_counter() - start:.1f} s", file=sys.stderr, flush=True)


def _run_one(pipeline, rec, settings, folder, dataset, robot, seed, report, progress) -> dict:
    rng = np.random.default_rng(seed)
    start = time.perf_counter()
    with stage(progress, f"running {pipeline.name}"):
        result: Result = pipeline.run(rec, settings, rng, progress_bar(progress))
    runtime = time.perf_counter() - start
    return _write_one(
        pipeline, rec, settings, folder, dataset, robot, seed, report, progress, result, runtime
    )


def _write_one(
    pipeline, rec, settings, folder, dataset, robot, seed, report, progress, result, runtime
) -> dict:
    """Write one Recording's outputs into ``folder``; return its metrics (``runtime`` [s] of the run)."""
    check_finite(result, pipeline.name)
    result = result.last_per_epoch()
    est = result.trajectory()
    _write_estimates(folder, result, est)
    span = float(result.t[-1] - result.t[0]) if len(result.t) > 1 and result.frame != "graph" else 0.0
    metrics = {
        "pipeline": pipeline.name,
        "dataset": dataset,
        "robot": robot,
        "kind": result.kind,
        "frame": result.frame,
        "steps": int(len(result.t)),
        "runtime_s": runtime,
        "realtime_factor": span / runtime if runtime > 0 and span > 0 else None,
        "settings": settings,
    }
    if result.origin is not None:
        metrics["origin"] = dict(result.origin)
    scores, fixes = _score(rec, result, metrics)
    if scores is not None:
        (folder / "groundtruth.tum").write_text(format_tum(scores.truth))
    if result.solver is not None:
        metrics["solver"] = dict(result.solver)
    metrics.update(result.extra_metrics)
    metrics["verdicts"] = verdicts(metrics, result.nis, result.nis_dof)
    metrics["counters"] = dict(result.counters)
    for name, data in result.files.items():
        (folder / name).write_bytes(data)
    write_json(folder / "metrics.json", metrics)
    if report:
        with stage(progress, "writing the report" + (f" of robot {robot}" if robot else "")):
            _report(folder, pipeline, rec, result, metrics, scores, fixes)
    return metrics


def check_finite(result: Result, name: str) -> None:
    """A run whose estimate is not finite diverged: a DivergenceError (exit status 3), not a result."""
    mean = np.asarray(result.mean, dtype=float)
    bad = ~np.all(np.isfinite(mean), axis=1) if mean.ndim == 2 else np.array([True])
    if np.any(bad):
        k = int(np.flatnonzero(bad)[0])
        when = f" at t = {result.t[k]!r} s" if mean.ndim == 2 else ""
        raise DivergenceError(
            f"{name} diverged: the estimate is not finite{when} ({int(bad.sum())} of {len(bad)} epochs)"
        )


def score_result(result: Result, truth: Trajectory | None) -> scoring.Scores | None:
    """The Result scored against ``truth`` as its description asks (kind, alignment, covariance); None
    without truth or when no estimate epoch falls in its span."""
    if truth is None or len(truth) == 0 or len(result.t) == 0:
        return None
    result = result.last_per_epoch()
    return scoring.score(
        result.trajectory(),
        truth,
        result.kind,
        result.alignment,
        result.error_cov(),
        drift_scores=result.scoring.get("drift"),
        outages=result.scoring.get("outages"),
        loops=result.scoring.get("loops"),
        health=result.scoring.get("health"),
    )


def _score(rec: Recording, result: Result, metrics: dict):
    """Add the scores against the recording's references to ``metrics``: ground truth (``scoring.score``),
    else GPS fixes for a planar estimate; the estimated map against the surveyed one. Returns the truth
    Scores (or None) and the fix series."""
    scores, fixes = score_result(result, rec.groundtruth), {}
    if scores is not None:
        metrics.update(scores.metrics)
    elif len(result.t) > 2 and "gnss" in rec and result.kind in ("pose2", "position2"):
        g = rec["gnss"]
        opts = result.scoring
        gnss, fixes = scoring.score_against_fixes(
            result.t,
            np.asarray(result.mean)[:, :2],
            g.t,
            np.asarray(g["xyz"], dtype=float)[:, :2],
            outlier_m=float(opts.get("gnss_outlier_m", 10.0)),
            align_distance_m=opts.get("gnss_align_distance_m"),
        )
        metrics.update(gnss)
    if result.landmarks is not None and rec.landmarks is not None:
        metrics.update(scoring.score_landmarks(result.landmarks, rec.landmarks))
    if result.grid is not None and scores is not None and "scans" in rec:
        metrics.update(grid_scores(rec, result, scores.metrics["T_truth_estimate"]))
    if "holdout" in result.scoring:
        metrics.update(scoring.holdout_errors(**result.scoring["holdout"]))
    return scores, fixes


def _write_estimates(folder: Path, result: Result, est: Trajectory) -> None:
    (folder / "estimate.tum").write_text(format_tum(est))
    extra = {"origin": json.dumps(dict(result.origin))} if result.origin is not None else {}
    np.savez(
        folder / "estimate.npz",
        t=result.t,
        mean=result.mean,
        cov=result.cov,
        state_labels=np.array(result.state_labels),
        cov_labels=np.array(result.cov_labels),
        kind=np.array(result.kind),
        frame=np.array(result.frame),
        alignment=np.array(result.alignment),
        **extra,
    )
    if result.states is not None:
        st = result.states
        np.savez(
            folder / "states.npz",
            t=st.t,
            values=st.values,
            labels=np.array(st.labels),
            units=np.array(st.units),
        )
    if result.landmarks is not None:
        (folder / "landmarks.csv").write_text(format_landmarks(result.landmarks))
    for name, points in result.point_clouds.items():
        write_ply(folder / f"{name}.ply", points, binary=True)
    if result.grid is not None:
        write_map(folder, result.grid)


def _report(folder, pipeline, rec, result, metrics, scores, fixes) -> None:
    t0 = rec.span[0] if rec.streams else (result.t[0] if len(result.t) else 0.0)
    timed = len(result.t) > 1 and result.frame != "graph"
    span = f" over {result.t[-1] - result.t[0]:.1f} s" if timed else ""
    alignment = {
        "none": "in the truth's frame, without alignment",
        "origin": "after making its first pose coincide with the truth's (odometry)",
        "se2": "after the planar rigid fit of the whole path to the truth (SLAM's own frame)",
        "se3": "after the rigid 3-D fit of the whole path to the truth",
        "sim3": "after the similarity fit of the whole path to the truth",
    }[result.alignment]
    summary = Section(
        "Summary",
        [
            f"Pipeline {pipeline.name}: {pipeline.summary}.",
            f"Recording {rec.name}: {len(result.t)} estimates ({result.kind}){span} in the {result.frame} "
            f"frame, scored {alignment}.",
            *(f"{name.upper().replace('_', ' ')}: {words}" for name, words in metrics["verdicts"].items()),
        ],
        tables=[
            metric_rows(metrics),
            [["setting", "value"]] + [[k, json.dumps(v)] for k, v in metrics["settings"].items()],
        ],
    )
    sections = [summary]
    T, truth, caption = np.eye(4), None, "Estimate"
    if scores is not None:
        T, truth = np.asarray(metrics["T_truth_estimate"]), scores.truth.xyz[:, :2]
        caption += " against ground truth"
    elif fixes:
        T[:3, :3], T[:3, 3], truth = fixes["R"], fixes["t_xy"], fixes["fixes"]
        caption += " against the GPS fixes"
    elif "T_truth_map" in metrics:
        T = np.asarray(metrics["T_truth_map"])
        caption += ", its map fitted to the surveyed landmarks"
    if result.alignment != "none" and (scores is not None or fixes or "T_truth_map" in metrics):
        caption += " (aligned)"
    covs = result.error_cov()[:, :2, :2] if result.alignment == "none" else None
    if covs is not None:
        caption += ", with 3-sigma ellipses"
    landmarks = rec.landmarks.xy[:, :2] if rec.landmarks is not None else None
    shown = np.asarray(result.mean)[:, :2] @ T[:2, :2].T + T[:2, 3]
    fig = figures.trajectory({pipeline.name: shown}, truth, covs, landmarks)
    if result.landmarks is not None and len(result.landmarks):
        est = result.landmarks.xy[:, :2] @ T[:2, :2].T + T[:2, 3]
        fig.axes[0].plot(est[:, 0], est[:, 1], "x", color="C3", ms=5, label="estimated landmarks")
        fig.axes[0].legend(loc="best", fontsize=8)
    summary.figures.append(("trajectory", fig, caption))
    if scores is not None:
        sections.append(_error_section(scores, t0, result.scoring.get("outages", [])))
    sections += result.sections
    write_report(folder, f"locmap {pipeline.name} on {metrics['dataset']}", sections)


def _error_section(scores, t0: float, outages=()) -> Section:
    """Errors against ground truth over time (seconds from the start), with 3-sigma bands, the aiding
    ``outages`` [[t0, t1], ...] shaded and each one's horizontal error, and the NEES against its per-epoch
    95% band where the frames agree."""
    s = scores.series
    t = s["t"] - t0
    labels = [f"{name} [{'rad' if name.startswith(('r', 'theta')) else 'm'}]" for name in s["labels"]]
    sec = Section("Errors and consistency")
    sigma = s.get("sigma", np.full(s["error"].shape, np.nan))
    fig = figures.errors_with_bounds(t, s["error"], sigma, labels)
    for ax in fig.axes:
        for a, b in outages:
            ax.axvspan(a - t0, b - t0, color="0.85", zorder=0)
    sec.figures.append(("errors", fig, "Errors against ground truth, with the 3-sigma bounds where known"))
    for i, (a, b) in enumerate(outages):
        fig = figures.outage_error(t, s["error"][:, :2], sigma[:, :2], (a - t0, b - t0))
        sec.figures.append((f"outage{i}", fig, "Horizontal error through the aiding outage (shaded)"))
    if "nees" in s and np.any(np.isfinite(s["nees"])):
        dof = s["error"].shape[1]
        lo, hi = chi2_interval(dof, 1, 0.95)
        fig = figures.consistency(t, s["nees"], lo, hi, "NEES", dof)
        sec.figures.append(("nees", fig, "NEES per epoch against its 95% chi-square band"))
    return sec


def _aggregate(pipeline, dataset, settings, per_robot: dict) -> dict:
    keys = [
        "ate_rmse_m",
        "ate_max_m",
        "heading_rmse_rad",
        "nees_mean",
        "nees_within_95",
        "coverage",
        "landmark_rmse_m",
    ]
    mean = {}
    for k in keys:
        vals = [m[k] for m in per_robot.values() if isinstance(m.get(k), int | float)]
        if vals:
            mean[k] = float(np.mean(vals))
    return {
        "pipeline": pipeline.name,
        "dataset": dataset,
        "robot": "all",
        "settings": settings,
        "mean": mean,
        "robots": per_robot,
    }


def write_json(path: Path, obj) -> None:
    path.write_text(json.dumps(obj, indent=2, default=_json_default) + "\n")


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serializable: {type(o).__name__}")
