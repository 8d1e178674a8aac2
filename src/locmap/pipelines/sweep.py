"""``locmap sweep``: one pipeline over a grid (or a random sample) of settings, seeds, datasets and robots.

Every combination is a task: one ``runner.run`` into its own run folder under the sweep's folder, with its own
seed, on a Dask cluster (a ``distributed.LocalCluster`` unless a scheduler address is given). A task whose
folder already holds metrics.json is not run again, so an interrupted sweep resumes where it stopped
(sweep-job.json keeps the fixed settings, so a resume with other ones is refused). The
rows (``table``: dataset, robot, seed, each swept setting, the run's scalar metrics) go to sweep.csv (and
sweep.parquet where pyarrow is installed), with a figure of one metric per combination (sweep.png).

Each run records in sweep.json whether the pipeline drew from its generator (``draws_random``): a pipeline
that draws nothing (every Kalman and least-squares pipeline on logged data) gives the same numbers for every
seed, and identical seeds are then no confirmation of anything. The dataset ``sim`` is the simulator's demo
scenario (``locmap.data.sim.demo_scenario``), simulated anew for each seed from ``data_seed(seed)``, a seed
independent of the pipeline's.
"""

from __future__ import annotations

import csv
import hashlib
import io
import itertools
import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..atomic import write_text
from ..data.recording import Recording
from ..errors import DivergenceError, InputError, LocmapError, SettingsError
from .base import Pipeline
from .registry import get
from .runner import run

SIM = "sim"
SWEEP_FILE = "sweep.json"
HEADLINE = ("ate_rmse_m", "horizontal_rmse_m", "gnss_rmse_m", "landmark_rmse_m", "nees_mean", "runtime_s")


@dataclass(frozen=True)
class Task:
    """One run of a sweep: dataset, robot (None for a single-robot dataset, "all" for a joint pipeline),
    pipeline seed and the swept settings' values."""

    dataset: str
    robot: str | None
    seed: int
    swept: dict = field(default_factory=dict)

    @property
    def folder(self) -> str:
        """The run folder's name: readable, and unique through a hash of the task."""
        key = json.dumps([self.dataset, self.robot, self.seed, self.swept], sort_keys=True)
        digest = hashlib.sha256(key.encode()).hexdigest()[:10]
        robot = f"-robot{self.robot}" if self.robot is not None else ""
        return f"{_safe(self.dataset)}{robot}-seed{self.seed}-{digest}"


@dataclass(frozen=True)
class Job:
    """What every task shares: the pipeline, the fixed settings (``--set``), the sweep folder and where and
    how much of each dataset to load (``start``, ``duration`` [s]; for ``sim`` the simulated duration)."""

    pipeline: str
    settings: dict
    out: str
    data_dir: str | None = None
    start: float = 0.0
    duration: float | None = None
    report: bool = False


def parse_grid(texts) -> dict[str, list]:
    """``--grid key=[v1, v2]``: each value a JSON list (of any JSON values, lists too)."""
    grid = {}
    for text in texts:
        key, sep, value = text.partition("=")
        key = key.strip()
        if not sep or not key:
            raise SettingsError(f"--grid expects key=[v1, v2, ...], got {text!r}")
        try:
            values = json.loads(value)
        except json.JSONDecodeError:
            values = None
        if not isinstance(values, list) or not values:
            raise SettingsError(f"--grid {key}: expected a non-empty JSON list, got {value!r}")
        if key in grid:
            raise SettingsError(f"--grid {key} given twice")
        grid[key] = values
    return grid


def parse_seeds(text: str) -> list[int]:
    """``--seeds``: ``A-B`` (inclusive), ``A,B,C`` or one number."""
    try:
        if "-" in text:
            a, b = text.split("-", 1)
            seeds = list(range(int(a), int(b) + 1))
        else:
            seeds = [int(s) for s in text.split(",")]
    except ValueError:
        seeds = []
    if not seeds or min(seeds) < 0:
        raise SettingsError(f"--seeds expects A-B, A,B,C or N (non-negative integers), got {text!r}")
    return seeds


def plan(
    pipeline: Pipeline,
    datasets: list[str],
    robots: dict[str, list[str | None]],
    seeds: list[int],
    grid: dict[str, list],
    settings: dict,
    sample: int | None = None,
    sample_seed: int = 0,
) -> list[Task]:
    """Every task of the sweep, each swept combination checked by ``Pipeline.resolve`` (with the fixed
    ``settings``) before anything runs. ``robots`` maps each dataset to its robots; ``sample`` draws that
    many of the setting combinations at random (without replacement) instead of taking them all."""
    fixed = set(grid) & set(settings)
    if fixed:
        raise SettingsError(f"setting(s) {', '.join(sorted(fixed))} given both by --grid and --set")
    keys = list(grid)
    combos = [dict(zip(keys, values, strict=True)) for values in itertools.product(*grid.values())]
    for combo in combos:
        resolved = pipeline.resolve({**settings, **combo})
        for k in keys:  # the canonical value (an int given where a float is meant, say)
            combo[k] = resolved[k]
    if sample is not None:
        if sample < 1:
            raise SettingsError(f"--sample must be at least 1, got {sample}")
        rng = np.random.default_rng(sample_seed)
        picked = rng.choice(len(combos), size=min(sample, len(combos)), replace=False)
        combos = [combos[i] for i in sorted(picked)]
    return [Task(d, r, s, combo) for d in datasets for r in robots[d] for combo in combos for s in seeds]


def robots_of(pipeline: Pipeline, dataset: str, robot: str | None, data_dir=None) -> list[str | None]:
    """The robots a ``--robot`` value means: "all" is every robot of a multi-robot dataset, one task each
    (one task of them all for a joint pipeline); "1,3" those; None the dataset's only robot."""
    if robot is None or dataset == SIM:
        if dataset == SIM and robot not in (None, "1"):
            raise SettingsError("--robot: the simulated dataset 'sim' has one robot")
        return [None]
    if robot == "all":
        if pipeline.joint:
            return ["all"]
        from ..data.datasets import load_recording

        recs = load_recording(dataset, robot="all", data_dir=data_dir)
        return [str(r.metadata.get("robot", i + 1)) for i, r in enumerate(recs)]
    names = [r.strip() for r in robot.split(",")]
    if not all(n.isdigit() and int(n) >= 1 for n in names):
        raise SettingsError(f"--robot expects all, N or N,M,... (numbers from 1), got {robot!r}")
    return names


def data_seed(seed: int) -> int:
    """The simulator's seed for pipeline seed ``seed``: a child of ``SeedSequence(seed)``, so the simulated
    data and the pipeline's own draws are independent streams."""
    return int(np.random.SeedSequence(seed).spawn(1)[0].generate_state(1, dtype=np.uint64)[0] >> 1)


def recording(job: Job, task: Task) -> Recording | list[Recording]:
    """The task's Recording (or the list of every robot's for ``robot="all"``), excerpted as ``job`` says."""
    if task.dataset == SIM:
        from ..data.sim import demo_scenario

        duration = 180.0 if job.duration is None else job.duration
        rec = demo_scenario(seed=data_seed(task.seed), duration=job.start + duration)
        return rec.excerpt(job.start, None) if job.start else rec
    from ..data.datasets import load_recording

    robot = task.robot if task.robot in (None, "all") else int(task.robot)
    rec = load_recording(task.dataset, robot=robot, data_dir=job.data_dir, cache=True)  # as locmap run
    if isinstance(rec, list) and robot is None:
        if len(rec) != 1:
            raise SettingsError(f"{task.dataset} holds {len(rec)} robots: choose with --robot N, N,M or all")
        rec = rec[0]
    if job.start or job.duration is not None:
        try:
            if isinstance(rec, list):
                return [r.excerpt(job.start, job.duration) for r in rec]
            return rec.excerpt(job.start, job.duration)
        except InputError as e:
            raise SettingsError(f"--start/--duration: {e}") from None
    return rec


def execute(job: Job, task: Task) -> dict:
    """Run one task into its folder (unless it holds metrics.json already); its table row, with ``status``
    ok, or diverged or failed and the ``error`` (a failed run leaves no folder: a resume runs it again)."""
    folder = Path(job.out) / task.folder
    if not (folder / "metrics.json").exists():
        pipeline = get(job.pipeline)
        try:
            run(
                _recording_draws(pipeline, task),
                recording(job, task),
                {**job.settings, **task.swept},
                folder,
                dataset=task.dataset,
                robot=task.robot,
                seed=task.seed,
                report=job.report,
            )
        except DivergenceError as e:
            return {**_task_columns(task), "status": "diverged", "error": str(e)}
        except LocmapError as e:  # this run's data do not suit its settings: the others go on
            return {**_task_columns(task), "status": "failed", "error": str(e)}
    return row(folder, task)


def row(folder: Path, task: Task) -> dict:
    """The table row of a finished run folder: the task's columns, then every number in metrics.json
    (nested objects' numbers as ``object.key``, settings and per-robot objects left out)."""
    metrics = json.loads((folder / "metrics.json").read_text())
    marks = sorted(folder.glob(f"**/{SWEEP_FILE}"))
    draws = json.loads(marks[0].read_text())["draws_random"] if marks else None
    out = {**_task_columns(task), "status": "ok", "draws_random": draws}
    out.update(row_numbers(metrics))
    return out


def table_csv(rows: list[dict]) -> str:
    """The rows as CSV: columns in order of first appearance; lists and objects as JSON."""
    columns = list(dict.fromkeys(k for r in rows for k in r))
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([_cell(r.get(c)) for c in columns])
    return buf.getvalue()


def write_table(rows: list[dict], out: Path) -> list[Path]:
    """sweep.csv, and sweep.parquet where pyarrow is installed; the paths written."""
    paths = [out / "sweep.csv"]
    write_text(paths[0], table_csv(rows))
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return paths
    columns = list(dict.fromkeys(k for r in rows for k in r))
    data = {c: [_parquet_cell(r.get(c)) for r in rows] for c in columns}
    tmp = out / ".sweep.parquet.tmp"
    pq.write_table(pa.table(data), tmp)
    tmp.replace(out / "sweep.parquet")
    return paths + [out / "sweep.parquet"]


def figure(rows: list[dict], swept: list[str], metric: str | None = None):
    """One metric (``metric``, else the first of ``HEADLINE`` present) per setting combination: every run a
    dot, the mean a bar; None when no run has a number to show."""
    from matplotlib.figure import Figure  # no pyplot: the user's backend stays as it is

    ok = [r for r in rows if r.get("status") == "ok"]
    metric = metric or next((m for m in HEADLINE if any(_finite(r.get(m)) for r in ok)), None)
    if metric is None:
        return None, None
    groups: dict[str, list[float]] = {}
    for r in ok:
        label = ", ".join(f"{k}={json.dumps(r.get(k))}" for k in swept) or "all runs"
        if _finite(r.get(metric)):
            groups.setdefault(label, []).append(float(r[metric]))
    fig = Figure(figsize=(max(4.0, 1.2 * len(groups) + 2), 3.5))
    ax = fig.subplots()
    for i, values in enumerate(groups.values()):
        ax.plot(np.full(len(values), i), values, "o", color="C0", alpha=0.6, ms=4)
        ax.plot([i - 0.3, i + 0.3], [np.mean(values)] * 2, color="C3", lw=2)
    ax.set_xticks(range(len(groups)), list(groups), rotation=20, ha="right", fontsize=8)
    ax.set_ylabel(metric)
    ax.set_title(f"{metric} per setting (dots: runs, bars: mean)", fontsize=9)
    fig.tight_layout()
    return fig, metric


def sweep(
    job: Job,
    tasks: list[Task],
    *,
    scheduler: str | None = None,
    workers: int = 2,
    processes: bool = True,
    progress=None,
) -> list[dict]:
    """Run ``tasks`` on Dask (the cluster at ``scheduler``, else a LocalCluster of ``workers`` single-threaded
    workers, in processes unless ``processes`` is False) and write the table and figure into ``job.out``;
    the rows, in the order of ``tasks``. ``progress(done, total, row)`` is called as each task ends."""
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise SettingsError('locmap sweep needs Dask: pip install "locmap[sweep]"') from None

    out = Path(job.out)
    out.mkdir(parents=True, exist_ok=True)
    _claim(out, job)
    if scheduler is None:
        cluster = LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=processes, dashboard_address=":0"
        )
    else:
        cluster = None
    try:
        with Client(scheduler or cluster) as client:
            futures = {client.submit(execute, job, t, pure=False): i for i, t in enumerate(tasks)}
            rows: list[dict | None] = [None] * len(tasks)
            for done, fut in enumerate(as_completed(futures), 1):
                rows[futures[fut]] = fut.result()
                if progress is not None:
                    progress(done, len(tasks), rows[futures[fut]])
    finally:
        if cluster is not None:
            cluster.close()
    write_table(rows, out)
    fig, _ = figure(rows, sorted({k for t in tasks for k in t.swept}))
    if fig is not None:
        fig.savefig(out / "sweep.png", dpi=110)
    return rows


def _claim(out: Path, job: Job) -> None:
    """Record in sweep-job.json what every run of ``out`` shares (pipeline, fixed settings, excerpt); a
    sweep resumed there with other ones would mix runs, so that is a SettingsError."""
    spec = {"pipeline": job.pipeline, "settings": job.settings, "start": job.start, "duration": job.duration}
    path = out / "sweep-job.json"
    if path.exists():
        before = json.loads(path.read_text())
        if before != json.loads(json.dumps(spec)):
            raise SettingsError(
                f"{out} holds a sweep of {json.dumps(before)}, not {json.dumps(spec)}: resume it with the "
                "same pipeline, --set and --start/--duration, or choose another --out"
            )
    else:
        write_text(path, json.dumps(spec, indent=2) + "\n")


def _recording_draws(pipeline: Pipeline, task: Task) -> Pipeline:
    """``pipeline`` whose Results also carry sweep.json: the task and whether the run drew from its
    generator (its bit generator's state changed)."""

    def wrapped(recordings, settings, rng, progress):
        before = json.dumps(rng.bit_generator.state, default=str)
        results = pipeline.run(recordings, settings, rng, progress)
        drew = json.dumps(rng.bit_generator.state, default=str) != before
        mark = json.dumps({**_task_columns(task), "draws_random": drew}, indent=2).encode() + b"\n"
        if isinstance(results, list):
            return [replace(r, files={**r.files, SWEEP_FILE: mark}) for r in results]
        return replace(results, files={**results.files, SWEEP_FILE: mark})

    return replace(pipeline, run=wrapped)


def _task_columns(task: Task) -> dict:
    return {"dataset": task.dataset, "robot": task.robot, "seed": task.seed, **task.swept}


def row_numbers(metrics: dict, prefix: str = "") -> dict:
    """The numbers of a metrics.json, nested objects' as ``object.key`` (settings and per-robot objects and
    the task's own columns left out)."""
    out = {}
    for k, v in metrics.items():
        if prefix == "" and k in ("settings", "robots", "dataset", "robot", "seed"):
            continue
        if isinstance(v, dict):
            out.update(row_numbers(v, f"{prefix}{k}."))
        elif isinstance(v, bool | int | float):
            out[prefix + k] = v
    return out


def _cell(v):
    if v is None:
        return ""
    return json.dumps(v) if isinstance(v, list | dict) else v


def _parquet_cell(v):
    return json.dumps(v) if isinstance(v, list | dict) else v


def _finite(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in Path(name).name) or "dataset"
