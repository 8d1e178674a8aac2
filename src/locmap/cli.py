"""The ``locmap`` command line: a thin layer over the library.

A user's mistake (a bad option, a malformed file, an unknown name) prints one line on stderr and exits 2;
a run that failed (a diverging estimate, ``DivergenceError``) prints one line and exits 3; an interrupted
command exits 130. Results go to stdout (``--json`` prints JSON only).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

from . import __version__
from .errors import DivergenceError, LocmapError, SettingsError

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if not hasattr(args, "func"):
        parser.print_help()
        return 2
    try:
        return args.func(args) or 0
    except LocmapError as e:
        print(f"locmap: error: {e}", file=sys.stderr)
        return 2
    except DivergenceError as e:
        print(f"locmap: failed: {e}", file=sys.stderr)
        return 3
    except FileNotFoundError as e:
        print(f"locmap: error: {e.filename or e}: no such file or directory", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("locmap: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="locmap", description="Mobile-robot localization and mapping.")
    p.add_argument("--version", action="version", version=f"locmap {__version__}")
    sub = p.add_subparsers(metavar="COMMAND")

    d = sub.add_parser("demo", help="simulate a robot, run filters on it, write an HTML report")
    d.add_argument("--out", type=Path, default=None, help="output folder (default runs/demo-<time>)")
    d.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    d.add_argument("--force", action="store_true", help="replace a non-empty output folder")
    d.set_defaults(func=_demo)

    e = sub.add_parser(
        "eval", help="trajectory error against a reference (APE/ATE or RPE), or compare saved results (res)"
    )
    e.add_argument("metric", choices=["ape", "rpe", "res"])
    e.add_argument("files", nargs="*", type=Path, help="REF EST (ape, rpe), or saved result files (res)")
    e.add_argument("--ref", type=Path, help="reference trajectory file (instead of the first file)")
    e.add_argument("--est", type=Path, help="estimated trajectory file (instead of the second file)")
    e.add_argument(
        "--format", choices=["auto", "tum", "kitti"], default="auto", help="file format (default: recognized)"
    )
    e.add_argument(
        "--align",
        choices=["none", "origin", "se2", "se3", "sim3", "scale"],
        help="alignment (default none; origin: the first poses made to coincide)",
    )
    e.add_argument(
        "-a", "--align-se3", action="store_true", help="align in SE(3) (evo's -a; with -s: Sim(3))"
    )
    e.add_argument("-s", "--correct-scale", action="store_true", help="correct the scale (alone: scale only)")
    e.add_argument(
        "-r",
        "--pose-relation",
        choices=["trans_part", "rot_part", "angle_deg", "angle_rad", "full"],
        default="trans_part",
        help="the error of each pose or pair (evo's -r; default trans_part, in metres)",
    )
    e.add_argument("--n-to-align", type=int, help="fit the alignment on the first N matched poses only")
    e.add_argument("--t-offset", type=float, default=0.0, help="seconds added to the estimate's times")
    e.add_argument(
        "--t-max-diff",
        "--max-diff",
        dest="max_diff",
        type=float,
        default=0.01,
        help="max timestamp difference [s] for matching (default 0.01)",
    )
    e.add_argument("--delta", type=float, default=1, help="RPE step between pose pairs (default 1)")
    e.add_argument("--delta-unit", choices=["frames", "m"], default="frames", help="unit of --delta")
    e.add_argument("--plot", action="store_true", help="write figures (PNG) and eval.html")
    e.add_argument("--plot-dir", type=Path, help="folder for --plot (default: the current folder)")
    e.add_argument("--save-results", type=Path, metavar="FILE", help="save the errors and statistics (JSON)")
    e.add_argument("--json", action="store_true", help="print only a JSON object of the statistics")
    e.set_defaults(func=_eval)

    r = sub.add_parser("run", help="run a pipeline on a dataset")
    r.add_argument("pipeline", nargs="?", help="pipeline name (see --list)")
    r.add_argument("--list", action="store_true", help="list the pipelines")
    r.add_argument(
        "--settings",
        action="store_true",
        help="list the pipeline's settings: defaults, units, types and bounds (--json: as JSON)",
    )
    r.add_argument("--dataset", help="dataset short name or path")
    r.add_argument("--data-dir", type=Path, help="where datasets are (else LOCMAP_DATA, else ../shared/data)")
    r.add_argument("--robot", help="robot number for multi-robot datasets, or 'all'")
    r.add_argument("--run", dest="run_name", help="run name inside a folder holding several (e.g. Plaza2)")
    r.add_argument("--out", type=Path, help="output folder (default runs/<pipeline>-<dataset>-<time>)")
    r.add_argument("--force", action="store_true", help="replace a non-empty output folder")
    r.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    r.add_argument("--start", type=float, default=0.0, help="run on an excerpt from START s after the start")
    r.add_argument("--duration", type=float, help="run on an excerpt DURATION s long")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a setting")
    r.add_argument("--config", type=Path, help="JSON or TOML file of settings (--set overrides it)")
    r.add_argument(
        "--profile",
        metavar="NAME|none|FILE",
        help="platform profile (default: the recording's platform; none: neutral defaults; or a TOML file)",
    )
    r.add_argument("--no-report", action="store_true", help="skip report.html and its figures")
    r.add_argument(
        "-q", "--quiet", action="store_true", help="no progress on stderr (shown only on a terminal)"
    )
    r.add_argument(
        "--json",
        action="store_true",
        help="print only metrics.json on stdout (with --settings or --list: those)",
    )
    r.set_defaults(func=_run)

    sw = sub.add_parser("sweep", help="run a pipeline over a grid of settings, seeds, datasets and robots")
    sw.add_argument("pipeline", help="pipeline name (locmap run --list)")
    sw.add_argument(
        "--dataset", action="append", required=True, help="dataset name or path, or sim (repeatable)"
    )
    sw.add_argument(
        "--data-dir", type=Path, help="where datasets are (else LOCMAP_DATA, else ../shared/data)"
    )
    sw.add_argument("--robot", help="all, N or N,M,...: one run per robot (all robots at once if joint)")
    sw.add_argument("--seeds", default="0", help="A-B, A,B,C or N (default 0)")
    sw.add_argument("--grid", action="append", default=[], metavar="KEY=[V1,V2]", help="swept setting")
    sw.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="fixed setting")
    sw.add_argument("--config", type=Path, help="JSON or TOML file of fixed settings (--set overrides it)")
    sw.add_argument("--sample", type=int, help="run N random setting combinations instead of all")
    sw.add_argument("--sample-seed", type=int, default=0, help="seed of --sample's draw (default 0)")
    sw.add_argument("--start", type=float, default=0.0, help="excerpt from START s after the start")
    sw.add_argument("--duration", type=float, help="excerpt DURATION s long (sim: simulated seconds)")
    sw.add_argument("--out", type=Path, help="sweep folder (default runs/sweep-<pipeline>-<time>)")
    sw.add_argument("--scheduler", help="address of a running Dask scheduler (default: a LocalCluster)")
    sw.add_argument("--workers", type=int, default=2, help="LocalCluster workers (default 2)")
    sw.add_argument("--threads", action="store_true", help="LocalCluster workers as threads, not processes")
    sw.add_argument("--report", action="store_true", help="write each run's report.html")
    sw.add_argument(
        "--consistency",
        action="store_true",
        help="the NEES averaged over the seeds per time step against its chi-square band (consistency.png)",
    )
    sw.add_argument(
        "--tune-nis",
        type=int,
        metavar="DOF",
        help="rank the combinations by how well the readings' NIS (DOF-dimensional) matches chi-square",
    )
    sw.add_argument("--json", action="store_true", help="print the table rows as JSON")
    sw.set_defaults(func=_sweep)

    ds = sub.add_parser("datasets", help="list, describe and convert datasets")
    dsub = ds.add_subparsers(metavar="ACTION")
    dl = dsub.add_parser("list", help="the datasets locmap knows and whether each is found")
    dl.add_argument("--data-dir", type=Path)
    dl.add_argument("--json", action="store_true")
    dl.set_defaults(func=_datasets_list)
    di = dsub.add_parser("info", help="summarize a dataset: duration, streams, landmarks, ground truth")
    di.add_argument("dataset", help="short name or path")
    di.add_argument("--data-dir", type=Path)
    di.add_argument("--robot")
    di.add_argument("--run", dest="run_name")
    di.add_argument("--json", action="store_true")
    di.set_defaults(func=_datasets_info)
    dc = dsub.add_parser(
        "convert",
        help="write a dataset as a locmap recording folder, or as a ROS bag (OUT ending in .bag: ROS 1; "
        ".bag2 or --ros2: ROS 2 folder); a run folder's estimate goes to a bag as nav_msgs/Path + Odometry",
    )
    dc.add_argument("dataset", help="short name or path (a ROS bag, or a run folder for a bag output)")
    dc.add_argument("out", type=Path, help="output folder, .bag file or ROS 2 bag folder")
    dc.add_argument("--ros2", action="store_true", help="write a ROS 2 bag (the default for OUT.bag2)")
    dc.add_argument(
        "--topic",
        action="append",
        default=[],
        metavar="ROLE=NAME",
        help="read role (scans, odometry, velocity, imu, gnss, groundtruth) from topic NAME of an input bag",
    )
    dc.add_argument("--data-dir", type=Path)
    dc.add_argument("--robot", help="N, or all (the default): a folder robotN/ per robot")
    dc.add_argument("--run", dest="run_name")
    dc.add_argument("--force", action="store_true")
    dc.set_defaults(func=_datasets_convert)
    df = dsub.add_parser("fetch", help="download datasets into the user cache, checked by SHA-256")
    df.add_argument("dataset", help="a dataset or data folder name (locmap datasets list), or all")
    df.add_argument("--mirror", help="base URL serving every file at URL/PATH (else LOCMAP_MIRROR)")
    df.add_argument(
        "--cache",
        type=Path,
        help="where to store them (else data/ in the user cache folder, searched for datasets)",
    )
    df.set_defaults(func=_datasets_fetch)
    ds.set_defaults(func=lambda a: ds.print_help() or 2)

    g = sub.add_parser("register", help="3-D registration of two point clouds (PCD or PLY) by ICP")
    g.add_argument("source", type=Path, help="point cloud to move (.pcd or .ply)")
    g.add_argument("target", type=Path, help="point cloud to register onto (.pcd or .ply)")
    g.add_argument("--init", type=Path, help="initial T_target_source: a text file of a 4x4 matrix")
    g.add_argument("--method", choices=["p2p", "p2plane", "gicp"], default="gicp", help="default gicp")
    g.add_argument("--voxel", type=float, help="voxel grid [m] (default: chosen from the size; 0: none)")
    g.add_argument("--max-distance", type=float, help="correspondence gate [m] (default: from the grid)")
    g.add_argument("--backend", choices=["auto", "numpy", "small_gicp"], default="auto", help="default auto")
    g.add_argument("--json", action="store_true", help="print the result as one JSON object")
    g.add_argument("--out", type=Path, help="folder for the overlay figure (overlay.png)")
    g.set_defaults(func=_register)
    return p


def _register(args) -> int:
    """``locmap register``: T_target_source, its covariance and the fit (``registration.files``)."""
    import numpy as np

    from .registration.files import read_cloud, read_init, register_files

    init = read_init(args.init) if args.init else None
    out = register_files(args.source, args.target, init, method=args.method, voxel=args.voxel,
                         max_distance=args.max_distance, backend=args.backend)  # fmt: skip
    if args.out:
        from .report.registration import overlay_figure

        args.out.mkdir(parents=True, exist_ok=True)
        fig = overlay_figure(
            read_cloud(args.source), read_cloud(args.target), np.array(out["T_target_source"])
        )
        fig.savefig(args.out / "overlay.png", dpi=110, bbox_inches="tight")
    if args.json:
        print(json.dumps(out))
        return 0
    with np.printoptions(precision=6, suppress=True, linewidth=120):
        print(f"T_target_source =\n{np.array(out['T_target_source'])}")
    with np.printoptions(precision=3, linewidth=120):
        print(f"covariance [x y z rx ry rz] [m^2, rad^2] =\n{np.array(out['covariance'])}")
    print(f"fitness {out['fitness']:.4f}, inlier RMSE {out['inlier_rmse_m']:.6f} m, iterations "
          f"{out['iterations']} ({'converged' if out['converged'] else 'not converged'})")  # fmt: skip
    print(f"voxel {out['voxel']:g} m, max distance {out['max_distance']:.4g} m, method {out['method']}, "
          f"backend {out['backend']}, points {out['points'][0]} -> {out['points'][1]}, "
          f"solve_s {out['solve_s']:.4f} s")  # fmt: skip
    if args.out:
        print(f"wrote {args.out / 'overlay.png'}")
    return 0


def _demo(args) -> int:
    from .pipelines.demo import run_demo

    out = args.out or Path("runs") / f"demo-{_stamp()}"
    metrics = run_demo(out, seed=args.seed, force=args.force)
    print(f"wrote {out / 'report.html'}")
    for k, v in metrics.get("summary", {}).items():
        print(f"  {k}: {v:.4g}" if isinstance(v, float) else f"  {k}: {v}")
    return 0


def _eval(args) -> int:
    if args.metric == "res":
        return _eval_res(args)
    from .evaluation.metrics import evaluate

    ref, est = _eval_files(args)
    summary, result = evaluate(
        args.metric,
        ref,
        est,
        fmt=args.format,
        align=_eval_alignment(args),
        delta=args.delta,
        delta_unit=args.delta_unit,
        max_diff=args.max_diff,
        n_to_align=args.n_to_align,
        relation=args.pose_relation,
        offset=args.t_offset,
    )
    if args.save_results:
        from .evaluation.results import save_result

        save_result(args.save_results, args.metric, args.pose_relation, summary, result, ref, est)
    if args.plot:
        _eval_plot(args, summary, result)
    if args.json:
        print(json.dumps(summary))
        return 0
    unit = f" {summary['unit']}" if summary["unit"] else ""
    count = (
        f"{summary['matched']} matched poses" if "matched" in summary else f"{summary['pairs']} pose pairs"
    )
    print(
        f"{args.metric.upper()} {args.pose_relation} (align {result.alignment.method}), {est} against {ref}:"
    )
    print(f"  {count}")
    for k in ("rmse", "mean", "median", "std", "min", "max", "sse"):
        print(f"  {k:>6}  {summary[k]:.6f}{unit + '^2' if k == 'sse' and unit else unit}")
    return 0


def _eval_files(args) -> tuple[Path, Path]:
    files = list(args.files)
    ref = args.ref or (files.pop(0) if files else None)
    est = args.est or (files.pop(0) if files else None)
    if ref is None or est is None or files:
        raise SettingsError("eval ape|rpe takes two trajectory files: REF EST (or --ref REF --est EST)")
    return ref, est


def _eval_alignment(args) -> str:
    """--align, or evo's flags: -a SE(3), -a -s Sim(3), -s alone the scale only."""
    flags = "sim3" if args.align_se3 and args.correct_scale else "se3" if args.align_se3 else None
    flags = "scale" if args.correct_scale and flags is None else flags
    if args.align is not None and flags is not None:
        raise SettingsError("give either --align or -a/-s, not both")
    return args.align or flags or "none"


def _eval_plot(args, summary: dict, result) -> None:
    from .evaluation.results import result_figures
    from .report.html import Section, write_report

    folder = args.plot_dir or Path(".")
    folder.mkdir(parents=True, exist_ok=True)
    stats = [["statistic", "value"]] + [[k, summary[k]] for k in ("rmse", "mean", "median", "std", "max")]
    unit = summary["unit"] or "-"
    section = Section(
        f"{args.metric.upper()} of {args.est or args.files[1]} against {args.ref or args.files[0]}",
        [f"Pose relation {args.pose_relation}, alignment {result.alignment.method}, unit {unit}."],
        tables=[stats],
        figures=result_figures(args.metric, summary["unit"], result),
    )
    path = write_report(folder, f"locmap eval {args.metric}", [section], filename="eval.html")
    if not args.json:
        print(f"wrote {path} and its figures")


def _eval_res(args) -> int:
    from .evaluation.results import compare_results

    if not args.files:
        raise SettingsError("eval res takes one or more files written by eval --save-results")
    rows, fig = compare_results(args.files)
    if args.json:
        print(json.dumps([dict(zip(rows[0], r, strict=True)) for r in rows[1:]]))
    else:
        _print_table(rows)
    if args.plot:
        from .report.html import Section, write_report

        folder = args.plot_dir or Path(".")
        folder.mkdir(parents=True, exist_ok=True)
        section = Section("Saved results compared", [], tables=[rows], figures=[("eval_res", fig, "Errors")])
        write_report(folder, "locmap eval res", [section], filename="eval_res.html")
    return 0


def _print_table(rows, indent: int = 0) -> None:
    """Rows of cells in columns: the first column left-aligned, the others right-aligned."""
    cells = [[_cell(v) for v in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(cells[0]))]
    for r in cells:
        first = r[0].ljust(widths[0])
        rest = (v.rjust(w) for v, w in zip(r[1:], widths[1:], strict=True))
        print(" " * indent + "  ".join([first, *rest]).rstrip())


def _cell(v) -> str:
    return f"{v:.6f}" if isinstance(v, float) else str(v)


def _run(args) -> int:
    from .pipelines.registry import get

    if args.list:
        _list_pipelines(args.json)
        return 0
    if not args.pipeline:
        raise SettingsError("name a pipeline (locmap run --list shows them)")
    pipeline = get(args.pipeline)
    if args.settings:
        _print_settings(pipeline, args.json)
        return 0
    if not args.dataset:
        raise SettingsError("--dataset is required (a short name from 'locmap datasets list', or a path)")
    from .data.datasets import detect_format, load_recording, resolve
    from .data.disk import TimeOrderWarning
    from .data.recording import Recording
    from .pipelines.base import parse_assignment
    from .pipelines.runner import run, stage

    settings = _config(args.config) if args.config else {}
    settings.update(parse_assignment(s) for s in args.set)
    pipeline.resolve(settings)  # fail on unknown keys before loading data
    profile = None
    if args.profile is not None:
        from .pipelines.profiles import load_profile

        profile = load_profile(args.profile)
    robot = args.robot
    if robot not in (None, "all"):
        try:
            robot = int(robot)
        except ValueError:
            raise SettingsError(f"--robot expects a number or 'all', got {args.robot!r}") from None
    path = resolve(args.dataset, data_dir=args.data_dir)
    progress = not (args.json or args.quiet)
    if detect_format(path) == "graph":  # graph pipelines read the file named in the metadata
        recordings = Recording(path.name, {}, metadata={"graph": str(path)})
    else:
        with stage(progress, f"loading {args.dataset}"), warnings.catch_warnings():
            warnings.simplefilter("ignore", TimeOrderWarning)  # a repair is printed from the metadata
            recordings = load_recording(
                args.dataset, robot=robot, run=args.run_name, data_dir=args.data_dir, cache=True
            )
        _print_repairs(recordings if isinstance(recordings, list) else [recordings])
    if isinstance(recordings, list) and robot is None:
        if len(recordings) != 1:
            raise SettingsError(
                f"{args.dataset} holds {len(recordings)} robots: choose one with --robot N or 'all'"
            )
        recordings = recordings[0]
    if args.start or args.duration is not None:
        recordings = _excerpt(recordings, args.start, args.duration)
    dataset = args.dataset if not Path(args.dataset).exists() else path.name
    out = args.out or Path("runs") / f"{pipeline.name}-{dataset}-{_stamp()}"
    metrics = run(
        pipeline,
        recordings,
        settings,
        out,
        dataset=dataset,
        robot=None if robot is None else str(robot),
        seed=args.seed,
        force=args.force,
        report=not args.no_report,
        progress=progress,
        profile=profile,
    )
    if args.json:
        print((out / "metrics.json").read_text(), end="")
    else:
        print(f"wrote {out}")
        _summary(metrics)
    return 0


def _list_pipelines(as_json: bool) -> None:
    """``run --list``: the pipelines under their topic's heading (``registry.TOPICS``), or with ``as_json``
    a JSON list of {name, topic, summary}."""
    from .pipelines.registry import TABLE, TOPICS, by_topic

    groups = by_topic()
    if as_json:
        rows = [
            {"name": n, "topic": t, "summary": TABLE[n].summary} for t, names in groups.items() for n in names
        ]
        print(json.dumps(rows))
        return
    width = max(map(len, TABLE))
    for i, (topic, names) in enumerate(groups.items()):
        print(("\n" if i else "") + TOPICS.get(topic, topic))
        for name in names:
            print(f"  {name:<{width}}  {TABLE[name].summary}")


def _print_repairs(recordings) -> None:
    """One line on stderr per file whose time stamps the loader sorted (``metadata["times_repaired"]``)."""
    for rec in recordings:
        for name, count in rec.metadata.get("times_repaired", {}).items():
            print(
                f"locmap: warning: {rec.name}: {name}: {count} time stamp(s) out of order, sorted by time",
                file=sys.stderr,
            )


def _sweep(args) -> int:
    from .pipelines import sweep
    from .pipelines.base import parse_assignment
    from .pipelines.registry import get

    pipeline = get(args.pipeline)
    settings = _config(args.config) if args.config else {}
    settings.update(parse_assignment(s) for s in args.set)
    if args.workers < 1:
        raise SettingsError(f"--workers must be at least 1, got {args.workers}")
    data_dir = str(args.data_dir) if args.data_dir else None
    robots = {d: sweep.robots_of(pipeline, d, args.robot, data_dir) for d in args.dataset}
    tasks = sweep.plan(
        pipeline,
        args.dataset,
        robots,
        sweep.parse_seeds(args.seeds),
        sweep.parse_grid(args.grid),
        settings,
        args.sample,
        args.sample_seed,
    )
    out = args.out or Path("runs") / f"sweep-{pipeline.name}-{_stamp()}"
    job = sweep.Job(pipeline.name, settings, str(out), data_dir, args.start, args.duration, args.report)

    def progress(done, total, row):
        if not args.json:
            where = f"{row['dataset']} robot {row['robot']} seed {row['seed']}"
            print(f"  [{done}/{total}] {where}: {row['status']}")

    rows = sweep.sweep(
        job,
        tasks,
        scheduler=args.scheduler,
        workers=args.workers,
        processes=not args.threads,
        progress=progress,
    )
    studies = []
    if args.consistency:
        from .pipelines.sweep_consistency import sweep_studies

        studies = sweep_studies(out, tasks, rows)
    tuned = None
    if args.tune_nis is not None:
        from .pipelines.sweep_tuning import nis_tuning, write_tuning

        tuned = nis_tuning(rows, list(dict.fromkeys(k for t in tasks for k in t.swept)), args.tune_nis)
        write_tuning(tuned, out)
    failed = 3 if any(r["status"] != "ok" for r in rows) else 0  # runs that failed: exit status 3
    if args.json:
        print(json.dumps(rows))
        return failed
    print(f"wrote {out / 'sweep.csv'} ({len(rows)} runs)")
    if tuned:
        best = tuned[0]
        print(
            f"  best NIS match: {json.dumps(best['settings'])}, NIS median {best['nis_median']:.3f} "
            f"(chi-square {best['expected']:.3f}), {out / 'tuning.json'}"
        )
    for label, study, path in studies:
        s = study.summary()
        print(
            f"  {label}: NEES mean {s['nees_mean']:.3f} over {s['runs']} runs, "
            f"{100 * s['fraction_inside']:.1f}% of {s['steps']} steps in the 95% band "
            f"(consistent: {s['consistent']}), {path}"
        )
    for r in rows:
        if r["status"] != "ok":
            print(f"  {r['status']}: {r['dataset']} robot {r['robot']} seed {r['seed']}: {r['error']}")
    real = [r for r in rows if r["dataset"] != sweep.SIM and r["status"] == "ok"]
    if real and not any(r["draws_random"] for r in real):
        print(
            f"  note: {pipeline.name} drew no random numbers on real data: every seed gives the same result"
        )
    return failed


SUMMARY_KEYS = (
    "horizontal_rmse_m",
    "vertical_rmse_m",
    "ate_rmse_m",
    "ate_max_m",
    "heading_rmse_rad",
    "rotation_rmse_rad",
    "landmark_rmse_m",
    "gnss_rmse_m",
    "error_per_100m",
    "nees_mean",
    "coverage",
    "runtime_s",
    "realtime_factor",
)


def _summary(metrics: dict) -> None:
    """The run's headline numbers on stdout: horizontal first for positions, then the ATE (with its
    alignment), verdicts, and a solver's final cost, iterations and whether it converged."""
    shown = metrics.get("mean", metrics)
    for k in SUMMARY_KEYS:
        if isinstance(shown.get(k), float):
            note = (
                f" (aligned {shown['ate_alignment']})"
                if k == "ate_rmse_m" and "ate_alignment" in shown
                else ""
            )
            print(f"  {k}: {shown[k]:.4g}{note}")
    for name, words in metrics.get("verdicts", {}).items():
        print(f"  {name}: {words}")
    _print_health(shown)
    solver = metrics.get("solver")
    if solver:
        state = "converged" if solver["converged"] else "did NOT converge"
        cost = solver["final_cost"]
        print(f"  solver: {state} after {solver['iterations']} iterations, final cost {cost:.6g}")
        if solver.get("stopped_at_limit"):
            print(f"  warning: the solve stopped at its iteration limit ({solver['max_iterations']})")


def _print_health(metrics: dict) -> None:
    """The health monitor's alarms and relocalizations, and, scored against the truth, the divergences it
    flagged and each injected fault's recovery time (seconds after the recording's start)."""
    if "health_alarms" not in metrics:
        return
    t0 = metrics["health_clock_start"]
    at = ", ".join(f"{t - t0:.1f}" for t in metrics["health_alarm_times"])
    fixes = ", ".join(f"{t - t0:.1f}" for t in metrics["relocalization_times"])
    alarms = f"{metrics['health_alarms']} alarm(s)" + (f" at {at} s" if at else "")
    print(f"  health: {alarms}; " + (f"relocalized at {fixes} s" if fixes else "no relocalization"))
    scored = metrics.get("health")
    if scored:
        print(f"  health: {scored['divergences_flagged']} of {scored['divergences']} divergences flagged")
        for f in scored["faults"]:
            rec = "never" if f["recovery_s"] is None else f"{f['recovery_s']:.1f} s"
            print(f"  fault {f['fault']} at {f['t0'] - t0:.1f} s: recovered after {rec}")


def _excerpt(recordings, start: float, duration: float | None):
    """``--start``/``--duration``: the excerpt of each recording (seconds from its first event)."""
    from .errors import InputError

    try:
        if isinstance(recordings, list):
            return [r.excerpt(start, duration) for r in recordings]
        return recordings.excerpt(start, duration)
    except InputError as e:
        raise SettingsError(f"--start/--duration: {e}") from None


def _print_settings(pipeline, as_json: bool) -> None:
    """The pipeline's settings: a table of name, default, unit, what is allowed and help, or with
    ``as_json`` a JSON list of ``Setting.as_json`` objects."""
    if as_json:
        print(json.dumps([s.as_json() for s in pipeline.settings]))
        return
    rows = [("setting", "default", "unit", "allowed", "help")]
    rows += [(s.name, json.dumps(s.default), s.unit, s.allowed(), s.help) for s in pipeline.settings]
    widths = [max(len(r[i]) for r in rows) for i in range(4)]
    for r in rows:
        print("  ".join(f"{c:<{w}}" for c, w in zip(r, widths, strict=False)) + "  " + r[4])


def _datasets_list(args) -> int:
    from .data.datasets import list_datasets
    from .data.paths import data_dirs

    rows = list_datasets(args.data_dir)
    if args.json:
        print(json.dumps([r._asdict() if hasattr(r, "_asdict") else r for r in rows], default=str))
        return 0
    print("looking in: " + ", ".join(str(p) for p in data_dirs(args.data_dir)))
    for r in rows:
        r = r._asdict() if hasattr(r, "_asdict") else r
        mark = "found  " if r["found"] else "missing"
        print(f"  {r['name']:<20} {mark} {r['kind']:<11} {r['path']}")
    return 0


def _datasets_info(args) -> int:
    from .data.datasets import info

    summary = info(args.dataset, data_dir=args.data_dir, robot=_robot(args.robot), run=args.run_name)
    if args.json:
        print(json.dumps(summary, default=str))
    else:
        _print_info(summary)
    return 0


def _print_info(summary: dict) -> None:
    """``datasets info`` for a person: what and where, then per recording its span and a table of streams
    (events, rate), or a graph's lines per tag, or the files of a dataset without a loader."""
    kind, fmt = summary.get("kind", ""), summary.get("format", "")
    what = kind if fmt in ("", kind) else f"{kind} ({fmt} format)"
    print(f"{summary['dataset']}: {what}, {summary['path']}")
    if kind == "graph":
        print(f"  {summary['vertices']} vertices, {summary['edges']} edges")
        _print_table([("tag", "lines")] + sorted(summary["lines_by_tag"].items()), indent=2)
    elif "files" in summary:
        print(f"  loader: {summary.get('loader', '-')}")
        _print_table([("file", "bytes")] + list(summary["files"].items()), indent=2)
    for rec in summary.get("recordings", [summary] if "streams" in summary else []):
        _print_recording(rec)


def _print_recording(rec: dict) -> None:
    start = rec["span_s"][0]
    meta = rec.get("metadata", {})
    clock = f" ({meta['clock']})" if meta.get("clock") else ""
    print(f"\n{rec['name']}: {rec['duration_s']:.1f} s of data, from t = {start:.3f} s{clock}")
    if meta.get("source"):
        print(f"  source: {meta['source']}")
    truth = rec.get("groundtruth_span_s")
    where = f", {truth[0] - start:+.1f} s to {truth[1] - start:+.1f} s from the start" if truth else ""
    print(f"  ground truth: {rec['groundtruth_poses'] or 'no'} poses{where}")
    print(f"  map: {rec['landmarks']} landmarks, {rec['beacons']} beacons")
    rows = [("stream", "events", "rate [Hz]")]
    for name, s in rec["streams"].items():
        rows.append((name, s["events"], "-" if s["rate_hz"] is None else f"{s['rate_hz']:.3g}"))
    _print_table(rows, indent=2)
    units = meta.get("units")
    if units:
        print("  units: " + ", ".join(f"{k} [{v}]" for k, v in units.items()))


def _datasets_convert(args) -> int:
    from .data.disk import write_recording, write_recordings

    if args.ros2 or args.out.suffix in (".bag", ".bag2"):
        return _convert_to_bag(args, args.ros2 or args.out.suffix == ".bag2")
    rec = _convert_input(args)
    if isinstance(rec, list) and len(rec) > 1:  # every robot, one recording folder robotN/ each
        write_recordings(rec, args.out, overwrite=args.force)
        print(f"wrote {args.out} ({len(rec)} robots)")
        return 0
    write_recording(rec[0] if isinstance(rec, list) else rec, args.out, overwrite=args.force)
    print(f"wrote {args.out}")
    return 0


def _convert_to_bag(args, ros2: bool) -> int:
    """``datasets convert`` into a ROS bag: a run folder's estimate, else the dataset's Recording."""
    import shutil

    from .data.formats.rosbag import is_bag
    from .data.formats.rosbag_write import write_bag, write_estimate_bag

    if args.out.exists():
        if not (args.force and is_bag(args.out)):
            raise SettingsError(f"{args.out} exists (--force replaces an existing bag)")
        if args.out.is_dir():
            shutil.rmtree(args.out)
        else:
            args.out.unlink()
    if (Path(args.dataset) / "estimate.tum").is_file():
        write_estimate_bag(args.dataset, args.out, ros2=ros2)
        print(f"wrote {args.out} (the estimate of run {args.dataset})")
        return 0
    rec = _convert_input(args)
    if isinstance(rec, list) and len(rec) > 1:
        raise SettingsError(f"{args.dataset} holds {len(rec)} robots; a bag takes one: give --robot N")
    skipped = write_bag(rec[0] if isinstance(rec, list) else rec, args.out, ros2=ros2)
    print(f"wrote {args.out}" + (f" (no ROS message for: {', '.join(skipped)})" if skipped else ""))
    return 0


def _convert_input(args):
    """The Recording(s) ``datasets convert`` reads: a bag with its ``--topic`` choices, else any dataset."""
    from .data.datasets import detect_format, load_recording, resolve
    from .data.formats.rosbag import read_bag

    path = resolve(args.dataset, args.data_dir)
    if args.topic or detect_format(path) == "rosbag":
        return read_bag(path, _topics(args.topic))
    return load_recording(args.dataset, robot=_robot(args.robot), run=args.run_name, data_dir=args.data_dir)


def _topics(pairs: list[str]) -> dict[str, str]:
    """``--topic ROLE=NAME`` arguments as a dict."""
    out = {}
    for pair in pairs:
        role, sep, name = pair.partition("=")
        if not sep or not role or not name:
            raise SettingsError(f"--topic expects ROLE=NAME, got {pair!r}")
        out[role] = name
    return out


def _datasets_fetch(args) -> int:
    from .data.fetch import fetch
    from .data.paths import fetched_dir

    paths = fetch(args.dataset, mirror=args.mirror, cache=args.cache, progress=True)
    print(f"fetched {len(paths)} files into {args.cache or fetched_dir()}")
    return 0


def _robot(value):
    if value is None or value == "all":
        return value
    try:
        return int(value)
    except ValueError:
        raise SettingsError(f"--robot expects a number, got {value!r}") from None


def _config(path: Path) -> dict:
    text = path.read_text()
    try:
        if path.suffix == ".toml":
            import tomllib

            return dict(tomllib.loads(text))
        return dict(json.loads(text))
    except (ValueError, TypeError) as e:
        raise SettingsError(
            f"{path}: not a valid {'TOML' if path.suffix == '.toml' else 'JSON'} settings file: {e}"
        ) from None


def _stamp() -> str:
    return time.strftime("%Y%m%d-%H%M%S")


if __name__ == "__main__":
    sys.exit(main())
