"""Run a pipeline on a Recording and write its outputs atomically into a run folder.

A run folder receives estimate.tum, estimate.npz, groundtruth.tum (with ground truth), metrics.json,
report.html with its PNG figures (unless ``report=False``) and whatever files the pipeline adds. Everything is
written into a temporary folder beside the target and renamed into place only when the run succeeded, so a
failed or interrupted run never damages what was there.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..data.formats.tum import write_tum
from ..data.recording import Recording
from ..data.trajectory import Trajectory
from ..errors import SettingsError
from ..evaluation.consistency import chi2_interval
from ..plot import figures
from ..report.html import Section, write_report
from .base import Pipeline, Result
from .scoring import score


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
) -> dict:
    """Run ``pipeline`` on one Recording (or several, into ``robotN/``), write ``out``; return metrics."""
    resolved = pipeline.resolve(settings)
    with staging(out, force) as tmp:
        if isinstance(recordings, Recording):
            if pipeline.joint:
                raise SettingsError(
                    f"pipeline {pipeline.name!r} estimates all robots at once: use --robot all"
                )
            metrics = _run_one(pipeline, recordings, resolved, tmp, dataset, robot, seed, report, progress)
        else:
            per_robot = {}
            if pipeline.joint:
                start = time.perf_counter()
                rng = np.random.default_rng(seed)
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
            write_json(tmp / "metrics.json", metrics)
    return metrics


@contextmanager
def staging(out: Path, force: bool = False) -> Iterator[Path]:
    """A temporary folder beside ``out`` that replaces ``out`` only if the block completes.

    A non-empty ``out`` is refused unless ``force``; on any error or interrupt the temporary folder is removed
    and ``out`` is left as it was.
    """
    out = Path(out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())) and not force:
        raise SettingsError(f"output folder {out} exists and is not empty; use --force to replace it")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        yield tmp
        _replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def progress_bar(enabled: bool):
    """A function wrapping an iterable in a progress bar on stderr when ``enabled`` and stderr is a TTY."""

    def wrap(iterable: Iterable, total: int | None = None, desc: str = ""):
        if not (enabled and sys.stderr.isatty()):
            return iterable
        from tqdm import tqdm

        return tqdm(iterable, total=total, desc=desc, file=sys.stderr, leave=False, mininterval=0.2)

    return wrap


def _run_one(pipeline, rec, settings, folder, dataset, robot, seed, report, progress) -> dict:
    rng = np.random.default_rng(seed)
    start = time.perf_counter()
    result: Result = pipeline.run(rec, settings, rng, progress_bar(progress))
    runtime = time.perf_counter() - start
    return _write_one(
        pipeline, rec, settings, folder, dataset, robot, seed, report, progress, result, runtime
    )


def _write_one(
    pipeline, rec, settings, folder, dataset, robot, seed, report, progress, result, runtime
) -> dict:
    """Write one Recording's outputs into ``folder``; return its metrics (``runtime`` [s] of the run)."""
    _write_estimates(folder, result)
    metrics = {
        "pipeline": pipeline.name,
        "dataset": dataset,
        "robot": robot,
        "steps": int(len(result.t)),
        "runtime_s": runtime,
        "realtime_factor": rec.duration / runtime if runtime > 0 and rec.duration > 0 else None,
        "settings": settings,
    }
    series = {}
    if rec.groundtruth is not None and len(result.t):
        truth_metrics, series = score(result, rec.groundtruth)
        metrics.update(truth_metrics)
        if series:
            write_tum(folder / "groundtruth.tum", Trajectory.from_planar(series["t"], series["truth"]))
    metrics.update(result.extra_metrics)
    metrics["counters"] = dict(result.counters)
    for name, data in result.files.items():
        (folder / name).write_bytes(data)
    write_json(folder / "metrics.json", metrics)
    if report:
        _report(folder, pipeline, rec, result, metrics, series)
    return metrics


def _write_estimates(folder: Path, result: Result) -> None:
    poses = np.zeros((len(result.t), 3))
    poses[:, :2] = result.mean[:, :2]
    if result.heading:
        poses[:, 2] = result.mean[:, 2]
    write_tum(folder / "estimate.tum", Trajectory.from_planar(result.t, poses))
    np.savez(
        folder / "estimate.npz",
        t=result.t,
        mean=result.mean,
        cov=result.cov,
        state_labels=np.array(result.state_labels),
    )


def _report(folder, pipeline, rec, result, metrics, series) -> None:
    rows = [["metric", "value"]] + [
        [k, v] for k, v in metrics.items() if isinstance(v, int | float) and not isinstance(v, bool)
    ]
    summary = Section(
        "Summary",
        [
            f"Pipeline {pipeline.name}: {pipeline.summary}",
            f"Recording {rec.name}, {rec.duration:.1f} s of data.",
        ],
        tables=[rows, [["setting", "value"]] + [[k, json.dumps(v)] for k, v in metrics["settings"].items()]],
    )
    truth = series.get("truth")
    landmarks = rec.landmarks.xy if rec.landmarks is not None else None
    fig = figures.trajectory({pipeline.name: result.mean}, truth, result.cov, landmarks)
    summary.figures.append(("trajectory", fig, "Estimate (3-sigma ellipses) against ground truth"))
    sections = [summary]
    if series:
        labels = ["x [m]", "y [m]", "theta [rad]"][: series["error"].shape[1]]
        err = Section("Errors and consistency")
        fig = figures.errors_with_bounds(series["t"], series["error"], series["sigma"], labels)
        err.figures.append(("errors", fig, "Errors against ground truth with the filter's 3-sigma bounds"))
        dof = series["error"].shape[1]
        lo, hi = chi2_interval(dof, 1, 0.95)
        fig = figures.consistency(series["t"], series["nees"], lo, hi, "NEES", dof)
        err.figures.append(("nees", fig, "NEES per epoch against its 95% chi-square band"))
        sections.append(err)
    sections += result.sections
    write_report(folder, f"locmap {pipeline.name} on {metrics['dataset']}", sections)


def _aggregate(pipeline, dataset, settings, per_robot: dict) -> dict:
    keys = ["ate_rmse_m", "ate_max_m", "heading_rmse_rad", "nees_mean", "nees_within_95"]
    mean = {}
    for k in keys:
        vals = [m[k] for m in per_robot.values() if k in m]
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


def _replace(tmp: Path, out: Path) -> None:
    """Move the finished run folder into place, replacing an old one only now that the new one is complete."""
    os.chmod(tmp, 0o755)
    if out.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old.", dir=out.parent))
        os.rmdir(old)
        os.replace(out, old)
        os.replace(tmp, out)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(tmp, out)
